"""Unit tests of the lateral MPC on the test scaffold's single-track vehicle (not the plant)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import osqp
import pytest
from motion_scaffold import SingleTrack

from controller.lateral_mpc import (
    LateralMpc,
    LateralMpcConfig,
    band_count,
    band_model,
    error_dynamics,
)
from controller.path_frame import PathFrame
from controller.types import Plan
from controller.vehicle import VehicleConfig
from mil.scripted_plans import lane_change_plan

VEHICLE = VehicleConfig()


def _car(vehicle: VehicleConfig = VEHICLE, **kw) -> SingleTrack:
    return SingleTrack.like(vehicle, **kw)


def _run(mpc: LateralMpc, car: SingleTrack, plan: Plan, duration: float) -> dict[str, np.ndarray]:
    rows = []
    while car.t < duration - 1e-9:
        out = mpc.step(car.ego(), plan)
        rows.append((car.t, out.lateral_error, out.heading_error, out.steering_wheel_angle, car.vx))
        car.step(out.steering_wheel_angle, 0.01)
    a = np.array(rows)
    return {"t": a[:, 0], "e1": a[:, 1], "e2": a[:, 2], "swa": a[:, 3], "vx": a[:, 4]}


def _circle_plan(radius: float, speed: float, length: float = 400.0) -> Plan:
    """A left-hand arc of constant radius starting at the origin along +x."""
    s = np.arange(0.0, length, 0.25)
    phi = s / radius
    n = s.size
    return Plan(
        t=s / speed,
        x=radius * np.sin(phi),
        y=radius * (1.0 - np.cos(phi)),
        vy=speed * np.sin(phi),
        ay=np.full(n, speed**2 / radius),
        heading=phi,
        curvature=np.full(n, 1.0 / radius),
        side=1,
        corridor_min=np.full(n, -50.0),
        corridor_max=np.full(n, 50.0),
    )


@pytest.mark.req("CA-CTL-001")
def test_error_model_steady_state_matches_textbook_understeer() -> None:
    """Steady cornering of the error model: steer = L k + K v^2 k and heading error = -beta.

    K = m (lr/Cf - lf/Cr)/L (understeer gradient, rad per m/s^2) and the side slip at the centre
    of gravity beta = lr k - m v^2 lf k/(Cr L), both from the textbook linear bicycle model.
    """
    v, kappa = 20.0, 0.01
    sys = error_dynamics(VEHICLE, v)
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    m, lf, lr, cf, cr = VEHICLE.mass, VEHICLE.lf, VEHICLE.lr, VEHICLE.cf, VEHICLE.cr
    length = lf + lr
    k_us = m * (lr / cf - lf / cr) / length
    delta = length * kappa + k_us * v**2 * kappa
    beta = lr * kappa - m * v**2 * lf * kappa / (cr * length)
    x = np.array([0.0, 0.0, -beta, 0.0, delta])
    derivative = a @ x + b @ np.array([delta, v * kappa])
    assert np.max(np.abs(derivative)) < 1e-9


@pytest.mark.req("CA-CTL-001")
def test_path_frame_signed_errors_on_a_circle() -> None:
    plan = _circle_plan(radius=100.0, speed=20.0)
    frame = PathFrame(plan)
    phi = 0.3
    inside = frame.project(90.0 * math.sin(phi), 100.0 - 90.0 * math.cos(phi))
    assert inside.lateral_error == pytest.approx(10.0, abs=1e-3)  # left of a left-hand arc
    assert inside.heading == pytest.approx(phi, abs=1e-3)
    # chords of 0.25 m turn by dphi = 0.0025 rad: seen from 10 m inside, the projection onto a
    # chord slides by up to 10 * dphi / 2 = 0.0125 m along it
    assert inside.s == pytest.approx(100.0 * phi, abs=0.013)
    assert inside.curvature == pytest.approx(0.01)
    beyond = frame.project(plan.x[-1] + 5.0 * math.cos(plan.heading[-1]), plan.y[-1])
    assert beyond.curvature == 0.0  # the straight extension past the end


@pytest.mark.req("CA-CTL-001")
@pytest.mark.parametrize("n", [2, 3, 4, 7, 61])
def test_path_frame_spline_is_scipys_not_a_knot_cubic(n: int) -> None:
    """The frame's resampling spline (its own fast evaluation) against scipy's CubicSpline."""
    from scipy.interpolate import CubicSpline

    from controller.path_frame import _spline_samples

    rng = np.random.default_rng(n)
    t = np.cumsum(rng.uniform(0.05, 0.2, n))
    values = np.column_stack([25.0 * t + rng.normal(0.0, 0.5, n), rng.normal(0.0, 2.0, n)])
    at = np.linspace(t[0], t[-1], 997)
    spline = CubicSpline(t, values)
    for order, got in enumerate(_spline_samples(t, values, at)):
        want = spline(at, order).T
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max()), order


@pytest.mark.req("CA-CTL-003")
def test_curvature_feedforward_steady_circle_without_error() -> None:
    """On a 150 m arc at 20 m/s the MPC settles on the steady-state steer with no lateral error."""
    speed, radius = 20.0, 150.0
    plan = _circle_plan(radius, speed)
    # the full side slip in the heading reference: the exact steady state of the CG on the path
    mpc = LateralMpc(LateralMpcConfig(heading_slip_share=1.0), VEHICLE)
    car = _car(vx=speed)
    log = _run(mpc, car, plan, duration=12.0)
    length = VEHICLE.lf + VEHICLE.lr
    k_us = VEHICLE.mass * (VEHICLE.lr / VEHICLE.cf - VEHICLE.lf / VEHICLE.cr) / length
    # the scaffold's tanh tires soften the stiffness slightly at 2.7 m/s^2: 5 % on the steer
    steady = VEHICLE.steering_ratio * (length / radius + k_us * speed**2 / radius)
    late = log["t"] > 8.0
    assert np.max(np.abs(log["e1"][late])) < 0.01
    assert np.mean(log["swa"][late]) == pytest.approx(steady, rel=0.05)


@pytest.mark.req("CA-CTL-002", "CA-CTL-005")
def test_lane_change_on_scaffold_respects_steering_limits() -> None:
    vehicle = replace(VEHICLE, steering_rate_limit=0.2, max_road_wheel_angle=0.3)
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=3.0, x0=0.0)
    config = LateralMpcConfig()
    mpc = LateralMpc(config, vehicle)
    log = _run(mpc, _car(vehicle), lc.plan, duration=float(lc.plan.t[-1]))
    road_wheel = log["swa"] / vehicle.steering_ratio
    rate = np.abs(np.diff(road_wheel)) / config.dt
    assert rate.max() <= vehicle.steering_rate_limit * (1 + 1e-9)
    assert np.abs(road_wheel).max() <= vehicle.max_road_wheel_angle
    assert np.abs(log["e1"]).max() < 0.1
    assert mpc.failures == 0


@pytest.mark.req("CA-CTL-002")
def test_large_initial_offset_is_corrected_within_limits() -> None:
    """A 2 m offset: angle and rate bounds hold while the car returns to the line."""
    vehicle = replace(VEHICLE, max_road_wheel_angle=0.03)
    plan = lane_change_plan(speed=20.0, width=0.0001, ay_peak=1.0, x0=0.0, settle=10.0).plan
    mpc = LateralMpc(LateralMpcConfig(), vehicle)
    log = _run(mpc, _car(vehicle, vx=20.0, y=2.0), plan, duration=8.0)
    road_wheel = log["swa"] / vehicle.steering_ratio
    assert np.abs(road_wheel).max() <= vehicle.max_road_wheel_angle * (1 + 1e-9)
    assert np.abs(road_wheel).max() > 0.9 * vehicle.max_road_wheel_angle  # the bound was active
    assert np.abs(np.diff(road_wheel)).max() <= vehicle.steering_rate_limit * 0.01 * (1 + 1e-9)
    assert abs(log["e1"][-1]) < 0.02


@pytest.mark.req("CA-CTL-002")
def test_takes_over_a_steered_car_without_a_jump() -> None:
    """Started in a steady curve with the wheels turned, the first command continues from the
    measured road-wheel angle (bumpless), within one cycle's rate of it."""
    speed, radius = 20.0, 150.0
    plan = _circle_plan(radius, speed)
    mpc = LateralMpc(LateralMpcConfig(), VEHICLE)
    car = _car(vx=speed)
    car.delta = 0.025  # about the steady steer of this arc
    car.yaw_rate = speed / radius
    first = mpc.step(car.ego(), plan).steering_wheel_angle / VEHICLE.steering_ratio
    step = LateralMpcConfig().rate_margin * VEHICLE.steering_rate_limit * 0.01
    assert abs(first - car.delta) <= step * (1 + 1e-9)


@pytest.mark.req("CA-CTL-003")
def test_steering_lag_compensation_reduces_tracking_error() -> None:
    """With a slow steering actuator (0.25 s), knowing its lag tracks; ignoring it does not."""
    slow = 0.25
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=3.0, x0=0.0)
    errors = {}
    for lag in (slow, 0.005):
        mpc = LateralMpc(LateralMpcConfig(), replace(VEHICLE, steering_lag=lag))
        log = _run(mpc, _car(steering_lag=slow), lc.plan, duration=float(lc.plan.t[-1]))
        errors[lag] = np.abs(log["e1"]).max()
    assert errors[slow] < 0.05
    assert errors[0.005] > 3.0 * errors[slow]


@pytest.mark.req("CA-CTL-004")
def test_speed_scheduled_without_new_solver_setup(monkeypatch: pytest.MonkeyPatch) -> None:
    """Braking at 4 m/s^2 through a lane change crosses many speed bands with one OSQP setup."""
    setups = []
    original = osqp.OSQP.setup

    def counting_setup(self, *args, **kwargs):
        setups.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(osqp.OSQP, "setup", counting_setup)
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=2.0, x0=0.0)
    mpc = LateralMpc(LateralMpcConfig(), VEHICLE)
    car = _car(ax_cmd=-4.0)
    log = _run(mpc, car, lc.plan, duration=lc.t_end)
    assert len(setups) == 1
    assert log["vx"][0] - log["vx"][-1] > 10.0  # crossed many 0.5 m/s bands
    assert np.abs(log["e1"]).max() < 0.1
    assert mpc.failures == 0


@pytest.mark.req("CA-CTL-004")
def test_deterministic_and_reset_equals_fresh() -> None:
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=3.0, x0=0.0)
    mpc = LateralMpc(LateralMpcConfig(), VEHICLE)
    first = _run(mpc, _car(), lc.plan, duration=4.0)
    mpc.reset()
    again = _run(mpc, _car(), lc.plan, duration=4.0)
    fresh = _run(LateralMpc(LateralMpcConfig(), VEHICLE), _car(), lc.plan, duration=4.0)
    assert np.array_equal(first["swa"], again["swa"])
    assert np.array_equal(first["swa"], fresh["swa"])


@pytest.mark.req("CA-CTL-004")
def test_speed_bands_built_on_first_use_and_shared_bit_for_bit() -> None:
    """A new controller builds only its starting band; a run builds the bands it reaches; a
    second controller of the same configuration builds none and repeats the run bit for bit."""
    band_model.cache_clear()
    cfg = LateralMpcConfig()
    lc = lane_change_plan(speed=25.0, width=3.5, ay_peak=2.0, x0=0.0)
    cold = LateralMpc(cfg, VEHICLE)
    assert band_model.cache_info().currsize == 1
    first = _run(cold, _car(ax_cmd=-4.0), lc.plan, duration=lc.t_end)
    built = band_model.cache_info().currsize
    assert 10 < built < band_count(cfg)  # the bands from 25 m/s down to the final speed
    warm = LateralMpc(cfg, VEHICLE)
    again = _run(warm, _car(ax_cmd=-4.0), lc.plan, duration=lc.t_end)
    assert band_model.cache_info().currsize == built
    assert np.array_equal(first["swa"], again["swa"])
    with pytest.raises(ValueError, match="speed band"):
        band_model(cfg, VEHICLE, band_count(cfg))


@pytest.mark.req("CA-CTL-012")
@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("horizon", 1, "horizon"),
        ("model_dt", 0.0, "model_dt"),
        ("r_steer", 0.0, "r_steer"),
        ("rate_margin", 1.5, "rate_margin"),
        ("q_heading", -1.0, "q_heading"),
    ],
)
def test_bad_config_is_refused_by_name(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LateralMpcConfig(**{field: value})


@pytest.mark.req("CA-CTL-012")
def test_bad_plan_is_refused() -> None:
    plan = lane_change_plan(speed=25.0, width=3.5, ay_peak=3.0, x0=0.0).plan
    short = replace(plan, y=plan.y[:-1])
    mpc = LateralMpc(LateralMpcConfig(), VEHICLE)
    with pytest.raises(ValueError, match="same length"):
        mpc.step(_car().ego(), short)
    bad = replace(plan, y=np.where(np.arange(plan.y.size) == 3, np.nan, plan.y))
    with pytest.raises(ValueError, match="finite"):
        mpc.step(_car().ego(), bad)
