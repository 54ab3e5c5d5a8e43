"""Plant validation, lateral: mirror symmetry, convergence, steering actuator, tire scale."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.plant import Plant, PlantInputs

H = 0.01


@pytest.fixture(scope="module")
def plant(fmu_path):
    p = Plant(fmu_path, vehicle="sedan")
    yield p
    p.close()


def _sine_steer(plant, sign: float, parameters=None, amplitude=0.02, duration=4.0):
    """One period of a road-wheel sine at 0.5 Hz at 25 m/s, then straight."""
    plant.reset(x0=0.0, y0=0.0, yaw0=0.0, v0=25.0, parameters=parameters or {})
    ratio = plant.vehicle["steering_ratio"]
    rows = []
    for k in range(int(round(duration / H))):
        t = k * H
        swa = sign * ratio * amplitude * math.sin(math.pi * t) if t < 2.0 else 0.0
        o = plant.step(PlantInputs(steering_wheel_angle=swa), H)
        rows.append((o.y, o.yaw, o.yaw_rate, o.ay))
    return np.array(rows)


@pytest.mark.req("PLT-007")
def test_mirrored_steering_gives_mirrored_motion(plant):
    left = _sine_steer(plant, +1.0, amplitude=0.04)
    right = _sine_steer(plant, -1.0, amplitude=0.04)
    for col, name in enumerate(("y", "yaw", "yaw_rate")):
        scale = np.abs(left[:, col]).max()
        assert scale > 1e-3, name
        assert np.abs(left[:, col] + right[:, col]).max() <= 1e-9 * scale, name


@pytest.mark.req("PLT-012")
def test_halving_the_internal_step_converges(plant):
    def stopping_distance(step):
        plant.reset(x0=0.0, v0=25.0, parameters={"internal_step": step})
        while plant.outputs.vx > 1.0:
            plant.step(PlantInputs(brake_decel=7.0), H)
        return plant.outputs.distance

    d1, d2 = stopping_distance(0.001), stopping_distance(0.0005)
    assert abs(d2 - d1) / d1 < 0.005
    r1 = np.abs(_sine_steer(plant, 1.0, {"internal_step": 0.001})[:, 2]).max()
    r2 = np.abs(_sine_steer(plant, 1.0, {"internal_step": 0.0005})[:, 2]).max()
    assert abs(r2 - r1) / r1 < 0.01


@pytest.mark.req("PLT-015")
def test_steering_actuator_lag_and_rate_limit(plant):
    plant.reset(x0=0.0, v0=0.0, parameters={})
    v = plant.vehicle
    ratio, tau, rate = v["steering_ratio"], v["steer_time_constant"], v["steer_rate_max"]
    # Small step (no rate limit): first-order lag reaches 63 % after one time constant.
    small = 0.01
    h = 0.001
    t63 = None
    for k in range(1, 500):
        o = plant.step(PlantInputs(steering_wheel_angle=ratio * small), h)
        if t63 is None and o.road_wheel_angle >= (1 - math.exp(-1)) * small:
            t63 = k * h
    assert t63 == pytest.approx(tau, rel=0.1)
    assert o.steering_wheel_angle == pytest.approx(ratio * o.road_wheel_angle)
    # Large step: the road-wheel angle moves at the rate limit.
    plant.reset(x0=0.0, v0=0.0, parameters={})
    a = plant.step(PlantInputs(steering_wheel_angle=ratio * 0.4), 0.1).road_wheel_angle
    b = plant.step(PlantInputs(steering_wheel_angle=ratio * 0.4), 0.1).road_wheel_angle
    assert (b - a) / 0.1 == pytest.approx(rate, rel=1e-9)


@pytest.mark.req("PLT-014")
def test_lateral_stiffness_scale_scales_cornering_stiffness(plant):
    def cornering_coefficient(scale):
        plant.reset(x0=0.0, v0=20.0, parameters={"tire_lat_stiffness_scale": scale})
        ratio = plant.vehicle["steering_ratio"]
        for _ in range(300):
            o = plant.step(PlantInputs(steering_wheel_angle=ratio * 0.002), H)
        return o.fy[2] / o.slip_angle[2]  # rear-left: small slip, no steer

    assert cornering_coefficient(0.8) / cornering_coefficient(1.0) == pytest.approx(0.8, rel=0.02)
