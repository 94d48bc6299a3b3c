"""semmap's mapping library: semantic graphs from narrated tours and urban communities.

No web code lives here; ``server/`` is a thin layer on top of this package.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
