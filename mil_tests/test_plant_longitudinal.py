"""Plant validation, longitudinal: standstill, braking at rest, coasting, straight braking, ABS."""

from __future__ import annotations

import math

import pytest

from models.plant import Plant, PlantInputs

H = 0.01
G = 9.81


@pytest.fixture(scope="module")
def plant(fmu_path):
    p = Plant(fmu_path, vehicle="sedan")
    yield p
    p.close()


@pytest.mark.req("PLT-001")
def test_standstill_without_input_stays_put(plant):
    plant.reset(x0=-2.2, y0=0.0, yaw0=0.0, v0=0.0, parameters={})
    start = plant.outputs
    for _ in range(1000):
        out = plant.step(PlantInputs(), H)
    assert out.t == pytest.approx(10.0)
    assert max(abs(out.vx), abs(out.vy), abs(out.yaw_rate)) < 1e-6
    assert max(abs(w) for w in out.wheel_speed) < 1e-6
    assert abs(out.x - start.x) < 1e-6 and abs(out.y - start.y) < 1e-6


@pytest.mark.req("PLT-002")
def test_braked_car_at_rest_holds_against_drive_torque(plant):
    plant.reset(x0=0.0, v0=0.0, parameters={})
    for _ in range(100):  # brakes build up (dead time 0.35 s + 0.3 s)
        plant.step(PlantInputs(brake_decel=5.0), H)
    held = plant.outputs
    assert held.brake_decel_level == pytest.approx(5.0)
    # Drive torque below the brake torque: the car must not creep, roll back or spin a wheel.
    drive = 0.5 * sum(held.brake_torque)
    for _ in range(500):
        out = plant.step(PlantInputs(brake_decel=5.0, drive_torque=drive), H)
        assert out.wheel_speed == (0.0, 0.0, 0.0, 0.0)
        assert abs(out.vx) < 1e-9
    assert abs(out.x - held.x) < 1e-9
    assert all(math.isfinite(v) for v in out.fx + out.fz + out.slip_ratio)


@pytest.mark.req("PLT-003")
def test_coasting_loses_speed_and_energy_monotonically(plant):
    plant.reset(x0=0.0, v0=25.0, parameters={})
    v = plant.vehicle
    mass, inertia = v["mass"], v["wheel_inertia"]

    def kinetic(o):
        return 0.5 * mass * (o.vx**2 + o.vy**2) + 0.5 * inertia * sum(w * w for w in o.wheel_speed)

    prev = plant.outputs
    for _ in range(2000):
        out = plant.step(PlantInputs(), H)
        assert out.vx < prev.vx
        assert kinetic(out) <= kinetic(prev)
        prev = out
    # Drag and rolling resistance only: it has slowed, but far from stopping after 20 s.
    assert 15.0 < out.vx < 24.0


def _brake(plant, mu: float, abs_enabled: float, demand: float = 7.0, h: float = H):
    plant.reset(x0=0.0, v0=25.0, parameters={"abs_enabled": abs_enabled})
    rows = [plant.outputs]
    while plant.outputs.vx > 0.01 and plant.time < 30.0:
        rows.append(plant.step(PlantInputs(brake_decel=demand, mu=(mu,) * 4), h))
    return rows


@pytest.mark.req("PLT-004")
def test_straight_braking_distance_matches_the_brake_phases(plant):
    rows = _brake(plant, mu=1.0, abs_enabled=1.0)
    v, a = 25.0, 7.0
    tau1, tau2 = plant.vehicle["brake_tau1"], plant.vehicle["brake_tau2"]
    expected = v * (tau1 + tau2 / 2) + v**2 / (2 * a)
    distance = rows[-1].x - rows[0].x
    assert abs(distance - expected) / expected < 0.03
    assert rows[-1].vx < 0.01


@pytest.mark.req("PLT-005")
def test_abs_on_low_friction_keeps_slip_and_deceleration(plant):
    mu = 0.3
    rows = _brake(plant, mu=mu, abs_enabled=1.0)
    braking = [o for o in rows if o.vx > 1.0]
    assert min(min(o.slip_ratio) for o in braking) > -0.3
    # Mean deceleration once the brake has built up (t >= tau1 + tau2) until 1 m/s.
    t_full = plant.vehicle["brake_tau1"] + plant.vehicle["brake_tau2"]
    full = [o for o in braking if o.t >= t_full]
    mean_decel = (full[0].vx - full[-1].vx) / (full[-1].t - full[0].t)
    assert mean_decel >= 0.8 * mu * G
    assert rows[-1].vx < 0.01


@pytest.mark.req("PLT-006")
def test_without_abs_the_wheels_lock_on_low_friction(plant):
    rows = _brake(plant, mu=0.3, abs_enabled=0.0)
    locked = [o for o in rows if o.vx > 5.0 and max(o.wheel_speed) == 0.0]
    assert locked, "no sample with all four wheels locked while the car still moves"
    assert min(locked[0].slip_ratio) == pytest.approx(-1.0)
