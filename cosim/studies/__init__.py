"""Studies: many runs and what they measure.

- :mod:`cosim.studies.runs` — :class:`~cosim.studies.runs.RunSpec` (one run of a study) and the
  grid that expands into them, :func:`~cosim.studies.runs.run_one`;
- :mod:`cosim.studies.store` — a study folder's tables (``results.parquet``, ``paths.parquet``);
- :mod:`cosim.studies.worker` — the child processes that run the specs, one simulation each;
- :mod:`cosim.studies.batch` — ``cosim batch``: resumable, fault isolated, local or on Dask;
- :mod:`cosim.studies.report` — ``cosim report``: the paper's tables and figures from a folder;
- :mod:`cosim.studies.bench` — ``cosim bench``: planner latency, spiral solvers, real time.

No cycles: batch uses runs, store and worker; worker uses runs; report reads the store.
"""
