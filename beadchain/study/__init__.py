"""Studies over many pairs: sweeps on dask into SQLite and the lambda fits (sweep), the
pitchfork picture (pitchfork)."""
