"""Archive re-evaluation: every recording of an archive re-taught with given settings,
summarised and compared with an earlier run (the batch runs on Dask: backend/services/batch.py)."""
