"""semmap's benchmarks, by area: ``mapping``, ``language``, ``urban``, ``service``.

Each script runs from the repository root as ``python -m benchmarks.<area>.<name>``; ``benchmarks/README.md``
indexes them with what each measures and its latest result files in ``benchmarks/results/``.
"""
