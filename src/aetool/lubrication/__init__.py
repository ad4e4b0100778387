"""Ring–liner mixed lubrication.

- :mod:`.case` — TOML case files → validated frozen dataclasses (``load_case``)
- :mod:`.simulate` — ``simulate(case, model="original")`` → :class:`.result.SimulationResult`
- :mod:`.reynolds` — the film-pressure problem alone (analytic benchmarks)
- :mod:`.film`, :mod:`.flowfactors`, :mod:`.contact`, :mod:`.viscosity` — the physics
- :mod:`._kernels` — the compiled solver; :mod:`._baseline` — its NumPy twin for benchmarks
- :mod:`.runfile` — RUN.h5 (atomic write, read back)
"""
