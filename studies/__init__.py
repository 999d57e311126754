"""Studies: seeded sessions of the closed loops, run on dask.distributed,
one row of metrics per session (sessions, the runner, the result table,
the statistics, figures and claims; the fault matrix's table)."""
