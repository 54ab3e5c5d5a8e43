"""Shared fixtures: the plant FMU is built once per machine (content-hashed, under a lock)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    from models.fmu_build import ensure_fmu

    return ensure_fmu()
