"""run.json says what made the run, field by field, each checked against an independent source
(hashlib over the files, fmpy's model description, importlib.metadata, platform)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
import tomllib
from datetime import UTC, datetime
from importlib.metadata import version
from pathlib import Path

import pytest
from fmpy import read_model_description

from mil.cli import main
from models.fmu_build import ensure_fmu, source_hash

ROOT = Path(__file__).resolve().parents[1]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.req("UX-003")
def test_run_json_field_by_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r152-run"
    argv = ["run", "stationary-low", "--profile", "r152", "--no-plots", "--out", str(out)]
    before = datetime.now(UTC).replace(microsecond=0)
    assert main(argv) == 0
    capsys.readouterr()
    run = json.loads((out / "run.json").read_text(encoding="utf-8"))
    assert set(run) == {
        "format", "command", "cwd", "created", "package", "python", "platform", "executable",
        "libraries", "profile", "scenario", "vehicle", "fmu", "wall_time",
    }  # fmt: skip
    assert run["format"] == 1
    assert run["command"] == ["mil", *argv]
    assert run["cwd"] == os.getcwd()
    created = datetime.fromisoformat(run["created"])
    assert created.tzinfo is not None and before <= created <= datetime.now(UTC)
    assert run["package"]["name"] == "mil-bench"
    assert run["package"]["version"] == version("mil-bench")
    assert run["package"]["code_version"].startswith(version("mil-bench"))
    assert run["python"] == platform.python_version()
    assert run["platform"] == platform.platform()
    assert run["executable"] == sys.executable
    for name, v in run["libraries"].items():
        assert v == version(name), name
    assert {"numpy", "fmpy", "osqp", "control", "scipy"} <= set(run["libraries"])

    profile_file = ROOT / "controller" / "profiles" / "r152.toml"
    assert run["profile"]["name"] == "r152"
    assert Path(run["profile"]["file"]) == profile_file.resolve()
    assert run["profile"]["sha256"] == _sha(profile_file)
    own = "vehicle" in tomllib.loads(profile_file.read_text(encoding="utf-8"))
    vehicle_file = profile_file if own else ROOT / "controller" / "vehicle_sedan.toml"
    assert Path(run["profile"]["controller_vehicle"]["file"]) == vehicle_file.resolve()
    assert run["profile"]["controller_vehicle"]["sha256"] == _sha(vehicle_file)

    assert run["scenario"] == {
        "name": "stationary-low",
        "source": "stationary-low",
        "sha256": _sha(out / "scenario.toml"),
    }
    plant_file = ROOT / "models" / "vehicles" / "sedan.toml"
    assert run["vehicle"] == {
        "name": "sedan",
        "file": str(plant_file.resolve()),
        "sha256": _sha(plant_file),
    }
    fmu = ensure_fmu()
    md = read_model_description(str(fmu))
    assert run["fmu"] == {
        "path": str(fmu),
        "source_hash": source_hash(),
        "sha256": _sha(fmu),
        "guid": md.guid,
        "fmi_version": "2.0",
        "model_name": "VehiclePlant",
        "generation_tool": md.generationTool,
    }
    assert isinstance(run["wall_time"], float) and run["wall_time"] > 0.0
    assert "wall_time" not in json.loads((out / "kpis.json").read_text(encoding="utf-8"))
