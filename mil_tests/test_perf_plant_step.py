"""The plant's one-call step (issue 18): `Plant.step` makes fmi2SetReal, fmi2DoStep and
fmi2GetReal in one foreign call; the reference is the same FMU stepped through fmpy's own
`FMU2Slave.setReal/doStep/getReal`, which must give the same outputs to the bit."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from models.plant import _INPUT_NAMES, _OUTPUT_NAMES, FmuError, Plant, PlantInputs, _description


def _inputs(k: int) -> PlantInputs:
    """A manoeuvre that visits every input: a steering sine, brake pulses, drive torque, split
    friction that changes."""
    return PlantInputs(
        steering_wheel_angle=1.2 * math.sin(2 * math.pi * k / 170),
        brake_decel=6.5 if 120 <= k % 300 < 200 else 0.0,
        drive_torque=900.0 if k % 300 >= 200 else 0.0,
        mu=(1.0, 0.35 if k > 250 else 1.0, 0.9, 0.9 - 0.0005 * k),
    )


def _flat(outputs) -> list[float]:
    """The outputs in _OUTPUT_NAMES order (per-wheel tuples spread out)."""
    values: list[float] = []
    for name in _OUTPUT_NAMES:
        base, _, wheel = name.rpartition("_")
        if wheel in ("fl", "fr", "rl", "rr") and hasattr(outputs, base):
            values.append(getattr(outputs, base)[("fl", "fr", "rl", "rr").index(wheel)])
        else:
            values.append(getattr(outputs, name))
    return values


def _bits(values: list[float]) -> bytes:
    return struct.pack(f"{len(values)}d", *values)


@pytest.mark.req("PRP-005")
def test_one_call_step_equals_fmpys_three_calls_to_the_bit(fmu_path: Path) -> None:
    fast = Plant(fmu_path, vehicle="sedan", v0=25.0)
    reference = Plant(fmu_path, vehicle="sedan", v0=25.0, instance_name="reference")
    try:
        md = {v.name: v.valueReference for v in _description(reference._unzipped).modelVariables}
        in_vr = [md[n] for n in _INPUT_NAMES]
        out_vr = [md[n] for n in _OUTPUT_NAMES]
        slave = reference._fmu
        t = 0.0
        for k in range(600):
            h = (0.01, 0.005, 0.0137)[k % 3]  # whole, half and off-grid steps
            u = _inputs(k)
            got = _flat(fast.step(u, h))
            slave.setReal(in_vr, [u.steering_wheel_angle, u.brake_decel, u.drive_torque, *u.mu])
            slave.doStep(t, h)
            t += h
            expected = slave.getReal(out_vr)
            assert _bits(got) == _bits(expected), f"step {k}"
        assert fast.time == t
        assert abs(fast.outputs.vx) > 1.0  # the manoeuvre moved the car
    finally:
        fast.close()
        reference.close()


@pytest.mark.req("PRP-005")
def test_a_refused_input_names_the_inputs_and_the_fmus_message(fmu_path: Path) -> None:
    with Plant(fmu_path, vehicle="sedan", v0=10.0) as plant:
        plant.step(PlantInputs(), 0.01)
        with pytest.raises(
            FmuError,
            match=r"setting the inputs .*brake_decel=-1\.0.*brake_decel_demand = -1 .*\[0, 15\]",
        ):
            plant.step(PlantInputs(brake_decel=-1.0), 0.01)
        assert plant.time == 0.01  # the refused step did not advance
        after = plant.step(PlantInputs(), 0.01)  # the instance stays usable
        assert after.t == pytest.approx(0.02)


@pytest.mark.req("PRP-005")
def test_a_refused_step_names_do_step_and_its_time(fmu_path: Path) -> None:
    with Plant(fmu_path, vehicle="sedan", v0=10.0) as plant:
        plant.step(PlantInputs(), 0.01)
        plant._time = 0.5  # not the FMU's last communication point: fmi2DoStep refuses
        with pytest.raises(FmuError, match=r"fmi2DoStep at t = 0\.5"):
            plant.step(PlantInputs(), 0.01)
