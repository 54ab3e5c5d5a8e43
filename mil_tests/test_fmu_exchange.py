"""FMU exchange: validation, import by fmpy, exported symbols, the single variable table,
rebuilding from the shipped sources, variable communication steps."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from models.fmu_build import SOURCE_DIR
from models.plant import Plant, PlantInputs


@pytest.mark.req("FMU-001")
def test_fmu_validates(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


@pytest.mark.req("FMU-002")
def test_simulate_fmu_with_an_input_table(fmu_path):
    signals = np.array(
        [(0.0, 0.0), (1.0, 0.0), (1.0, 6.0), (3.0, 6.0)],
        dtype=[("time", np.float64), ("brake_decel_demand", np.float64)],
    )
    result = simulate_fmu(
        str(fmu_path),
        start_time=0.0,
        stop_time=3.0,
        output_interval=0.01,
        input=signals,
        start_values={"v0": 20.0},
        output=["vx", "ax", "brake_decel_level"],
    )
    t, ax = result["time"], result["ax"]
    assert ax[(t > 0.5) & (t < 1.3)].max() > -0.5  # coasting, then the dead time
    assert ax[t > 2.0].min() < -5.5  # braking after dead time and build-up
    assert result["vx"][-1] < 20.0 - 6.0 * 1.0


@pytest.mark.req("FMU-003")
def test_only_fmi2_symbols_are_exported(fmu_path, tmp_path):
    nm = shutil.which("nm")
    assert nm is not None, "nm not found: install binutils (it comes with the C compiler)"
    with zipfile.ZipFile(fmu_path) as archive:
        archive.extract("binaries/linux64/VehiclePlant.so", tmp_path)
    out = subprocess.run(
        [nm, "-D", "--defined-only", str(tmp_path / "binaries/linux64/VehiclePlant.so")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    names = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert "fmi2DoStep" in names and "fmi2Instantiate" in names
    assert [n for n in names if not n.startswith("fmi2")] == []


@pytest.mark.req("FMU-004")
def test_description_and_header_come_from_one_table(fmu_path):
    with (SOURCE_DIR / "variables.csv").open(newline="") as f:
        table = {row["name"]: row for row in csv.DictReader(f)}
    md = read_model_description(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    assert set(variables) == set(table)
    for name, v in variables.items():
        row = table[name]
        assert v.valueReference == int(row["vr"]), name
        assert v.causality == row["causality"], name
        assert v.type == row["type"], name
        if v.type == "Real":  # FMI 2.0: a Boolean has no unit
            assert v.unit == row["unit"] and v.unit, name
        assert v.description == row["description"] and v.description, name
        if v.causality != "output" and v.type == "Real":
            assert float(v.start) == float(row["start"]), name
        elif v.causality != "output":
            assert v.start == {"1": "true", "0": "false"}[row["start"]], name
    with zipfile.ZipFile(fmu_path) as archive:
        header = archive.read("sources/vm_variables.h").decode()
        names = archive.namelist()
    defines = dict(re.findall(r"#define VM_VR_(\w+) (\d+)u", header))
    assert {k.lower(): int(v) for k, v in defines.items()} == {
        n: int(r["vr"]) for n, r in table.items()
    }
    assert md.guid in header
    outputs = {u.variable.name for u in md.outputs}
    assert outputs == {n for n, r in table.items() if r["causality"] == "output"}
    assert "sources/buildDescription.xml" in names
    for src in md.buildConfigurations[0].sourceFileSets[0].sourceFiles:
        assert f"sources/{src}" in names


def _manoeuvre(plant: Plant) -> list:
    """Every output at every 10 ms step of a 3 s steer, counter-steer and brake manoeuvre."""
    rows = []
    for k in range(300):
        swa = 1.0 if k < 100 else -0.5
        rows.append(
            plant.step(PlantInputs(steering_wheel_angle=swa, brake_decel=2.0 * (k > 50)), 0.01)
        )
    return rows


@pytest.mark.req("FMU-005")
def test_fmpy_compile_rebuilds_an_identical_fmu(fmu_path, tmp_path):
    copy = tmp_path / "VehiclePlant.fmu"
    shutil.copy(fmu_path, copy)
    with zipfile.ZipFile(copy) as archive:
        original = archive.read("binaries/linux64/VehiclePlant.so")
    subprocess.run(
        [sys.executable, "-m", "fmpy.cli", "compile", str(copy)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    with zipfile.ZipFile(copy) as archive:
        rebuilt = archive.read("binaries/linux64/VehiclePlant.so")
    assert rebuilt != original  # it really was recompiled
    a, b = Plant(fmu_path, v0=20.0), Plant(copy, v0=20.0)
    try:
        assert _manoeuvre(a) == _manoeuvre(b)
    finally:
        a.close()
        b.close()


@pytest.mark.req("FMU-013")
def test_results_do_not_depend_on_how_steps_are_cut(fmu_path):
    plant = Plant(fmu_path, v0=20.0)
    try:

        def run(steps):
            plant.reset(v0=20.0)
            for h in steps:
                out = plant.step(PlantInputs(steering_wheel_angle=0.5, brake_decel=3.0), h)
            return out

        ten = run([0.01] * 100)
        assert _same(ten, run([0.001] * 1000))
        assert _same(ten, run([0.02] * 50))
        odd = run([0.0137] * 73)  # remainders off the 1 ms grid
        assert odd.t == pytest.approx(1.0001)
        assert odd.x == pytest.approx(ten.x, abs=0.05)
        assert odd.yaw_rate == pytest.approx(ten.yaw_rate, rel=0.02)
    finally:
        plant.close()


def _same(a, b) -> bool:
    return {k: v for k, v in vars(a).items() if k != "t"} == {
        k: v for k, v in vars(b).items() if k != "t"
    }


@pytest.mark.req("FMU-001")
def test_mil_fmu_validate_and_info(fmu_path, capsys):
    from mil.cli import main

    assert main(["fmu", "validate"]) == 0
    assert "no problems" in capsys.readouterr().out
    assert main(["fmu", "info"]) == 0
    out = capsys.readouterr().out
    assert "brake_decel_demand" in out and "steer_rate_max" in out
