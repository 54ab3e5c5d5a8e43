"""Endurance: instantiate/free cycles in one process do not grow its memory."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from models.fmu_build import ensure_build

SCRIPT = Path(__file__).with_name("fmu_endurance.py")
MB = 1 << 20


def _cycles(*args: str) -> dict:
    unzipped = str(ensure_build().unzipped)
    done = subprocess.run(
        [sys.executable, str(SCRIPT), unzipped, *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.req("FMU-023")
def test_ten_thousand_cycles_grow_resident_memory_by_under_1_mb(fmu_path):
    result = _cycles("--cycles", "10000")
    assert result["cycles"] == 10_000 and result["failures"] == 0
    assert result["growth_bytes"] < 1 * MB, result


@pytest.mark.req("FMU-023")
def test_the_measurement_sees_memory_the_fmu_keeps(fmu_path):
    # Positive control: not freeing the FMU state each cycle must show up in the same figure.
    result = _cycles("--cycles", "300", "--leak-states")
    kept = (300 - 100) * result["state_bytes"]
    assert result["failures"] == 0
    assert result["growth_bytes"] > 0.8 * kept > 1 * MB, result
