"""semmap's web service: a thin FastAPI layer over :mod:`mapping`."""
