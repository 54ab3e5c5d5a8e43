"""A test FMU built from fmu_src/ with every variable renamed and the steering scaled, and the
`[plant]` table that maps the bench onto it.

The copy's variable table gets other names (`veh_` + the name in upper camel case) and
`steering_ratio` starts at 1, so the FMU's steering input and output are road-wheel angles: the
bench's steering-wheel angle times 1/16 (the sedan's ratio). 1/16 is a power of two, so the
scaled signals carry exactly the built-in plant's numbers and the runs must be bit-identical.
"""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path

from models.fmu_build import SOURCE_DIR, FmuBuild, ensure_build

SEDAN_STEERING_RATIO = 16.0  # models/vehicles/sedan.toml
SCALED = ("steering_wheel_angle_cmd", "steering_wheel_angle")
NOT_MAPPED = ("steering_ratio",)  # its value comes from [plant.start], not from the vehicle set


def renamed(name: str) -> str:
    return "veh_" + "".join(part.capitalize() for part in name.split("_"))


def rename_table(text: str) -> str:
    """The variable table with every name replaced and steering_ratio's start set to 1."""
    rows = list(csv.DictReader(io.StringIO(text)))
    for row in rows:
        if row["name"] == "steering_ratio":
            row["start"] = "1.0"
        row["name"] = renamed(row["name"])
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def build_renamed_fmu(work: Path) -> FmuBuild:
    """Copies fmu_src/ to `work`, renames its table and builds it (content-hashed cache)."""
    src = work / "fmu_src"
    if not src.exists():
        shutil.copytree(SOURCE_DIR, src, ignore=shutil.ignore_patterns("__pycache__"))
        table = src / "variables.csv"
        table.write_text(rename_table(table.read_text(encoding="utf-8")), encoding="utf-8")
    return ensure_build(src)


def original_names() -> list[tuple[str, str]]:
    """(name, causality) of every variable of the built-in table."""
    with (SOURCE_DIR / "variables.csv").open(newline="", encoding="utf-8") as f:
        return [(r["name"], r["causality"]) for r in csv.DictReader(f)]


def plant_table(fmu: Path, drop: tuple[str, ...] = ()) -> str:
    """The `[plant]` TOML table for the renamed FMU, with every bench signal mapped except
    `drop` and steering_ratio."""
    factor = 1.0 / SEDAN_STEERING_RATIO
    lines = ["[plant]", f'fmu = "{fmu}"', "", "[plant.map]"]
    for name, _ in original_names():
        if name in drop or name in NOT_MAPPED:
            continue
        if name in SCALED:
            lines.append(f'{name} = {{ name = "{renamed(name)}", scale = {factor!r} }}')
        else:
            lines.append(f'{name} = "{renamed(name)}"')
    lines += ["", "[plant.start]", f"{renamed('steering_ratio')} = 1.0", ""]
    return "\n".join(lines)


# A right-positive lateral convention (y, yaw and every lateral quantity the other way round,
# as in SAE J670's y-right axes): the FMU's left wheels are then the bench's right ones.
LATERAL = (
    "steering_wheel_angle_cmd",
    "y",
    "yaw",
    "vy",
    "yaw_rate",
    "ay",
    "road_wheel_angle",
    "steering_wheel_angle",
    "side_slip",
    "roll",
    "roll_rate",
    "y0",
    "yaw0",
) + tuple(f"{g}_{w}" for g in ("slip_angle", "fy") for w in ("fl", "fr", "rl", "rr"))
_SWAP = {"fl": "fr", "fr": "fl", "rl": "rr", "rr": "rl"}


def mirrored_plant_table(fmu: Path) -> str:
    """The `[plant]` table that reads the renamed FMU as if it used y-right axes: the bench
    then drives the mirror image of its own manoeuvre, which a symmetric car turns back into
    the same run (up to the order of floating-point sums over the wheels)."""
    factor = 1.0 / SEDAN_STEERING_RATIO
    lines = ["[plant]", f'fmu = "{fmu}"', "", "[plant.map]"]
    for name, _ in original_names():
        if name in NOT_MAPPED:
            continue
        stem, _, wheel = name.rpartition("_")
        target = f"{stem}_{_SWAP[wheel]}" if wheel in _SWAP else name
        scale = factor if name in SCALED else 1.0
        sign = -1 if name in LATERAL else 1
        lines.append(f'{name} = {{ name = "{renamed(target)}", scale = {scale!r}, sign = {sign} }}')
    lines += ["", "[plant.start]", f"{renamed('steering_ratio')} = 1.0", ""]
    return "\n".join(lines)
