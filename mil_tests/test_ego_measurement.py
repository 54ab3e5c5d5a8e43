"""Issue 14: the ego state reaches the controller through a measurement model (wheel speeds and
IMU with noise and bias, `[ego_sensors]`), seeded per step so a run and its forks agree."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mil.ego_measurement import EgoSensorSpec, ego_state
from mil.runner import run_scenario
from mil.scenario import load_scenario

OUT = SimpleNamespace(
    x=10.0, y=0.5, yaw=0.01, vx=20.0, vy=0.1, yaw_rate=0.02, ax=-3.0, ay=0.4,
    road_wheel_angle=0.002, steering_wheel_angle=0.03,
)  # fmt: skip
SPEC = EgoSensorSpec(
    wheel_speed_noise=0.05, wheel_speed_scale=0.01, accel_noise=0.1, accel_bias=0.05,
    yaw_rate_noise=0.002, yaw_rate_bias=0.001, seed=7,
)  # fmt: skip
N = 4000


@pytest.mark.req("TRF-009")
def test_ideal_sensors_pass_the_plant_state_through():
    ego = ego_state(OUT, 1.23)
    assert (ego.t, ego.vx, ego.ax, ego.ay, ego.yaw_rate) == (1.23, 20.0, -3.0, 0.4, 0.02)


@pytest.mark.req("TRF-009")
def test_measured_signals_carry_the_specified_bias_and_noise():
    samples = [ego_state(OUT, 0.01 * k, SPEC, k) for k in range(N)]
    vx = np.array([e.vx for e in samples])
    ax = np.array([e.ax for e in samples])
    r = np.array([e.yaw_rate for e in samples])
    tol = 4.0 / np.sqrt(N)  # 4 standard errors of a mean, in units of sigma
    assert vx.mean() == pytest.approx(20.0 * 1.01, abs=tol * 0.05)  # 1 % scale error
    assert ax.mean() == pytest.approx(-3.0 + 0.05, abs=tol * 0.1)
    assert r.mean() == pytest.approx(0.02 + 0.001, abs=tol * 0.002)
    assert vx.std() == pytest.approx(0.05, rel=0.1) and ax.std() == pytest.approx(0.1, rel=0.1)
    # the same step gives the same sample (a fork replays it), another seed another one
    assert ego_state(OUT, 0.5, SPEC, 50) == samples[50]
    other = EgoSensorSpec(**{**SPEC.__dict__, "seed": 8})
    assert ego_state(OUT, 0.5, other, 50).ax != samples[50].ax


@pytest.mark.req("TRF-009")
def test_the_controller_still_avoids_with_production_grade_ego_signals(fmu_path):
    noisy = {f"ego_sensors.{k}": v for k, v in SPEC.__dict__.items()}
    scenario = load_scenario("stationary-high", noisy)
    a = run_scenario(scenario, fmu_path=fmu_path, plots=False, reference=False).kpis
    b = run_scenario(scenario, fmu_path=fmu_path, plots=False, reference=False).kpis
    assert a["collision"] is False and a["maneuver"] == "steer"
    assert {k: a[k] for k in ("min_distance", "final_gap")} == {
        k: b[k] for k in ("min_distance", "final_gap")
    }  # deterministic
