"""Shared fixtures: the plant FMU is built once per machine (content-hashed, under a lock)."""

from __future__ import annotations

import os

# Tiny matrices everywhere: OpenBLAS threads only spin against each other on 2 cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run: a CI verdict never depends on luck.
settings.register_profile("mil", derandomize=True)
settings.load_profile("mil")


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    from models.fmu_build import ensure_fmu

    return ensure_fmu()
