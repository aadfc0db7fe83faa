"""The workflow: one store for every product, Dask clusters, parameter sweeps.

Rooms: ``store`` (products — packings, run files, strain records, summaries — keyed by
a digest of what made them, published atomically, reused only when the key matches),
``products`` (the packings, run files and strain records every study makes, through the
store), ``cluster`` (a client given, a running scheduler or a local Dask cluster, one code
path), ``messages`` (the package's ``logging`` records, and the command's lines of them),
``tasks`` (one run of a sweep and its measurement: an impulse decay or a fluctuating
state), ``sweep`` (a TOML spec of varied parameters over seeds, run on Dask, with its
tables) and ``scaling`` (the exponents of a sweep's quantities over seeds).

Reduced units throughout: σ, m, K, τ.
"""
