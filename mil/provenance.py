"""What made a result: one provenance record, written by every command that writes results.

`record(...)` gathers the command line, the package version and commit, Python, the platform,
the versions of the libraries that shape the numbers, the controller profile (name, file,
SHA-256), the vehicle files of the plant and of the controller (SHA-256 each), the scenario (name,
source, SHA-256 of the scenario as run) and the plant FMU (path, source hash, SHA-256, GUID, FMI
and generation tool). `write(path, rec)` saves it as JSON. A run folder's `run.json` is this
record plus `wall_time` (it changes from run to run; `kpis.json` stays bit-identical).
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

FORMAT = 1
LIBRARIES = ("numpy", "scipy", "fmpy", "osqp", "control", "matplotlib", "asammdf")


def sha256_of(path: Path) -> str | None:
    """The file's SHA-256, None when it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _file(path: Path) -> dict[str, Any]:
    return {"file": str(Path(path).resolve()), "sha256": sha256_of(path)}


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


@cache
def code_version() -> str:
    """The package version and, in a git checkout, its commit (`+dirty` with local changes)."""
    try:
        base = version("mil-bench")
    except PackageNotFoundError:
        base = "unknown"
    repo = Path(__file__).resolve().parents[1]
    try:
        described = subprocess.run(
            ["git", "-C", str(repo), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True,
            text=True,
            timeout=20,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return base
    return f"{base}+{described}" if described else base


@cache
def package() -> dict[str, Any]:
    """The bench's own version and, in a git checkout, its commit (`+dirty` with local edits)."""
    return {"name": "mil-bench", "version": _version("mil-bench"), "code_version": code_version()}


def profile_info(profile: str) -> dict[str, Any]:
    """The controller profile: its name, its file and that file's hash, and the controller's
    vehicle file (the profile's own [vehicle] table, else the identified vehicle file)."""
    from common.errors import UserError
    from common.schema import read_toml
    from mil.controller_files import CONTROLLER_VEHICLE_FILE, profile_path

    path = profile_path(profile)
    info: dict[str, Any] = {"name": profile, **_file(path)}
    try:
        own = "vehicle" in read_toml(path, "controller profile")
    except UserError:
        own = False
    info["controller_vehicle"] = (
        {"file": info["file"], "sha256": info["sha256"]} if own else _file(CONTROLLER_VEHICLE_FILE)
    )
    return info


def scenario_info(scenario: Any) -> dict[str, Any]:
    """The scenario's name, where it came from and the hash of the scenario as run."""
    from mil.scenario import scenario_to_toml

    text = scenario_to_toml(scenario)
    return {
        "name": scenario.name,
        "source": scenario.source,
        "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
    }


def vehicle_info(name: str) -> dict[str, Any]:
    """The plant's vehicle parameter set: its name, file and hash."""
    from models.vehicle_params import load_vehicle_set

    return {"name": name, **_file(load_vehicle_set(name).path)}


@cache
def fmu_info(fmu: Path) -> dict[str, Any]:
    """The plant FMU: its path, the hash of its build's sources (its cache folder's name), its
    SHA-256, and from modelDescription.xml its GUID, FMI version and generation tool."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {
        "path": str(fmu),
        "source_hash": Path(fmu).parent.name,
        "sha256": sha256_of(fmu),
        "guid": md.guid,
        "fmi_version": md.fmiVersion,
        "model_name": md.modelName,
        "generation_tool": md.generationTool,
    }


def record(
    command: Sequence[str] | None = None,
    *,
    profile: str | None = None,
    scenario: Any = None,
    fmu: Path | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The provenance record of one command; the parts not given are None."""
    return {
        "format": FORMAT,
        "command": ["mil", *command] if command is not None else None,
        "cwd": str(Path.cwd()),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "package": package(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "executable": sys.executable,
        "libraries": {name: _version(name) for name in LIBRARIES},
        "profile": profile_info(profile) if profile is not None else None,
        "scenario": scenario_info(scenario) if scenario is not None else None,
        "vehicle": vehicle_info(scenario.ego.vehicle) if scenario is not None else None,
        "fmu": fmu_info(Path(fmu)) if fmu is not None else None,
        **(extra or {}),
    }


def write(path: Path, rec: Mapping[str, Any]) -> Path:
    """Save a provenance record as JSON at `path`."""
    path.write_text(json.dumps(rec, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def write_beside(path: Path, rec: Mapping[str, Any]) -> Path:
    """Save the record of the command that wrote the single file `path` beside it, as
    `PATH.provenance.json` (a report, an export, an identified vehicle file)."""
    return write(path.with_name(path.name + ".provenance.json"), rec)
