"""Campaigns: sweeps of scenario variations run on worker processes or Dask, stored in SQLite."""
