"""FMU-019: seeded fuzzing of the FMI 2.0 API in a child process (a crash or hang fails)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmi2_ctypes import LEGAL, STATES, binary_path

from models.fmu_build import ensure_build

FUZZER = Path(__file__).resolve().parent / "fmu_fuzz.py"
CALLS = 100_000
TIMEOUT_S = 300


def _fuzz(seed: int, calls: int) -> dict:
    so = binary_path(ensure_build().unzipped)
    command = [sys.executable, str(FUZZER), "--so", str(so), "--seed", str(seed)]
    done = subprocess.run(
        [*command, "--calls", str(calls)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,  # a hang raises TimeoutExpired: the test fails
        check=False,
    )
    assert done.stdout.strip(), f"fuzzer exited {done.returncode} with no summary: {done.stderr}"
    summary = json.loads(done.stdout)
    assert summary["mismatches"] == 0, summary["examples"]
    # A crash (signal) shows as a negative return code, a disagreement as 1.
    assert done.returncode == 0, done.stderr
    return summary


@pytest.mark.req("FMU-019")
@pytest.mark.parametrize("seed", [1, 2])
def test_fuzzed_calls_never_crash_and_every_illegal_call_is_an_error(fmu_path, seed):
    s = _fuzz(seed, CALLS)
    assert s["calls"] >= CALLS
    assert s["illegal"] > 0.3 * s["calls"] and s["legal"] > 0.2 * s["calls"]
    assert s["diverged"] > 20  # legal steps of the unstable parameter set reach the error state
    assert all(s["states"][state] > 1000 for state in STATES), s["states"]
    assert all(s["functions"].get(fn, 0) > 500 for fn in LEGAL), s["functions"]
    assert s["functions"]["fmi2Instantiate"] > 100 and s["functions"]["fmi2FreeInstance"] > 100
    assert {"OK", "Discard", "Error", "NULL", "instance"} <= set(s["statuses"])


@pytest.mark.req("FMU-019")
def test_the_same_seed_gives_the_same_run(fmu_path):
    first, again, other = _fuzz(7, 5000), _fuzz(7, 5000), _fuzz(8, 5000)
    assert first == again
    assert other["digest"] != first["digest"]
