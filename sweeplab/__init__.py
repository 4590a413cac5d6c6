"""Sweeps: many identification flights over vehicles, noise, lag, excitation, estimators and seeds.

A neutral package (it may import both ``sim_vehicle`` and ``gcs_estimator``; ``gcs_estimator`` never
imports it except lazily, for ``gcs-estimator sweep``):

- ``setup``      one flight's configurations from a drawn parameter set (no files)
- ``inproc``     one flight in one process: the simulator's World behind its own MAVLink link and the
                 service's per-sample pipeline, joined by direct calls instead of UDP (same frames)
- ``listen_setup``, ``listen_flight``, ``listen_metrics``   mode "listen": the vehicle under its autopilot
                 personality, a scripted SystemID pilot and listen's pipeline in one process; its row
- ``reference``  the batch least-squares reference of each flight, on the telemetry the service saw
- ``metrics``    truth, errors, time to 2 %, the result row
- ``spec``       SPEC.toml → the list of runs (strict validation, one-line errors)
- ``tasks``      the task functions Dask runs (one flight per task)
- ``engine``     Dask (LocalCluster or a scheduler address), retries, progress, resume
- ``table``      the Parquet result table (atomic rewrites: a partial table is always usable)
- ``report``     tables (text/markdown) and PNG plots from the table
- ``cli``        ``gcs-estimator sweep`` (docs/sweeps.md)
- ``warm_jit``   one short flight that compiles and caches the numba kernels (``make install`` runs it)
"""
