"""FMU state across processes: serialized in one Python process, continued in another."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from models.fmu_build import ensure_build

SCRIPT = Path(__file__).with_name("fmu_state_process.py")


def _side(role: str, unzipped: Path, state: Path, rows: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), role, str(unzipped), str(state), str(rows)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _outputs(unzipped: Path, rows: Path) -> dict[str, np.ndarray]:
    variables = read_model_description(str(unzipped)).modelVariables
    outputs = [v.name for v in variables if v.causality == "output"]
    table = np.frombuffer(rows.read_bytes()).reshape(-1, len(outputs))
    return {n: table[:, i] for i, n in enumerate(outputs)}


@pytest.mark.req("FMU-022")
def test_state_serialized_in_one_process_continues_in_another(fmu_path, tmp_path):
    unzipped = ensure_build().unzipped
    state, saved, loaded = tmp_path / "state.bin", tmp_path / "saved.f64", tmp_path / "loaded.f64"
    first = _side("save", unzipped, state, saved)
    assert first.returncode == 0, first.stderr
    second = _side("load", unzipped, state, loaded)
    assert second.returncode == 0, second.stderr
    assert loaded.read_bytes() == saved.read_bytes()
    out = _outputs(unzipped, loaded)
    # The continuation steers, brakes and meets low friction: a non-trivial span to agree on.
    assert np.ptp(out["yaw_rate"]) > 0.1 and out["brake_decel_level"].max() > 2.5
    assert out["vx"][0] > 20.0  # the saver's 22 m/s, not the loader's own v0 of 5 m/s


@pytest.mark.req("FMU-022")
def test_corrupted_state_file_is_refused_in_the_other_process(fmu_path, tmp_path):
    unzipped = ensure_build().unzipped
    state, saved, loaded = tmp_path / "state.bin", tmp_path / "saved.f64", tmp_path / "loaded.f64"
    assert _side("save", unzipped, state, saved).returncode == 0
    data = bytearray(state.read_bytes())
    data[0] ^= 0xFF  # the magic
    state.write_bytes(bytes(data))
    second = _side("load", unzipped, state, loaded)
    assert second.returncode != 0
    assert "fmi2DeSerializeFMUstate" in second.stderr
    assert not loaded.exists()
