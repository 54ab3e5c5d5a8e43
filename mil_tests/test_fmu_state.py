"""FMU exchange: FMU state get/set, serialization, reset, independent instances."""

from __future__ import annotations

import pytest

from models.plant import Plant, PlantInputs

H = 0.01


def _run(plant: Plant, seconds: float, k0: int = 0) -> list:
    rows = []
    for k in range(k0, k0 + int(round(seconds / H))):
        swa = 1.5 if (k // 50) % 2 else -1.0
        rows.append(
            plant.step(PlantInputs(steering_wheel_angle=swa, brake_decel=1.0 * (k > 150)), H)
        )
    return rows


@pytest.fixture
def plant(fmu_path):
    p = Plant(fmu_path, v0=22.0)
    yield p
    p.close()


@pytest.mark.req("FMU-006")
def test_get_step_set_step_is_bit_identical(plant):
    _run(plant, 1.0)
    state = plant.get_state()
    first = _run(plant, 2.0, 100)
    plant.set_state(state)
    assert plant.time == state.time and plant.outputs == state.outputs
    again = _run(plant, 2.0, 100)
    assert again == first


@pytest.mark.req("FMU-007")
def test_serialized_state_continues_in_a_fresh_instance(plant, fmu_path):
    _run(plant, 1.0)
    state = plant.get_state()
    expected = _run(plant, 2.0, 100)
    fresh = Plant(fmu_path, v0=5.0, instance_name="fresh")
    try:
        fresh.set_state(state)
        assert _run(fresh, 2.0, 100) == expected
    finally:
        fresh.close()


@pytest.mark.req("FMU-008")
def test_reset_equals_fresh_and_instances_are_independent(plant, fmu_path):
    _run(plant, 1.5)
    plant.reset(v0=22.0)
    other = Plant(fmu_path, v0=22.0, instance_name="other")
    try:
        # Interleaved steps: neither instance sees the other's inputs or state.
        for k in range(200):
            a = plant.step(PlantInputs(steering_wheel_angle=1.0), H)
            b = other.step(PlantInputs(brake_decel=3.0 * (k > 20)), H)
            assert a.y != b.y or k == 0
        fresh = Plant(fmu_path, v0=22.0, instance_name="fresh")
        try:
            plant.reset(v0=22.0)
            assert _run(plant, 2.0) == _run(fresh, 2.0)
        finally:
            fresh.close()
        solo = Plant(fmu_path, v0=22.0, instance_name="solo")
        try:
            other.reset(v0=22.0)
            for k in range(200):
                b_mixed = other.step(PlantInputs(brake_decel=3.0 * (k > 20)), H)
                plant.step(PlantInputs(steering_wheel_angle=-2.0), H)
                assert b_mixed == solo.step(PlantInputs(brake_decel=3.0 * (k > 20)), H)
        finally:
            solo.close()
    finally:
        other.close()
