"""Unit tests of the longitudinal controller on the scaffold point mass (not the plant)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from motion_scaffold import PointMass

from controller.longitudinal import LongitudinalConfig, LongitudinalController
from controller.vehicle import VehicleConfig

# the controller's belief; the scaffold deliberately differs (brake gain 0.97, more drag, heavier
# rotating parts, more rolling resistance) so that the feedback has something to correct
VEHICLE = VehicleConfig(
    brake_gain=1.0, drag_area=0.65, rotating_mass=40.0, rolling_resistance=0.012
)


def _run(ctrl, car, target, duration: float, ax_limit: float = 9.0) -> dict[str, np.ndarray]:
    rows = []
    while car.t < duration - 1e-9:
        a = target(car.t)
        brake, torque = ctrl.step(car.ego(), a, ax_limit)
        rows.append((car.t, a, car.ax, car.v, brake, torque))
        car.step(brake, torque, 0.01)
    a = np.array(rows)
    return {k: a[:, i] for i, k in enumerate(("t", "target", "ax", "v", "brake", "torque"))}


@pytest.mark.req("CA-CTL-009")
def test_feedforward_of_zero_target_is_the_driving_resistance() -> None:
    """First cycle at 25 m/s with no history: torque = (drag + rolling) * wheel radius."""
    ctrl = LongitudinalController(LongitudinalConfig(kp=0.0), VEHICLE)
    car = PointMass(25.0)
    brake, torque = ctrl.step(car.ego(), 0.0, 9.0)
    drag = 0.5 * 1.2 * 0.65 * 25.0**2
    rolling = 0.012 * 1600.0 * 9.81
    assert brake == 0.0
    assert torque == pytest.approx((drag + rolling) * 0.31, rel=1e-9)


@pytest.mark.req("CA-CTL-008")
def test_brake_steps_through_dead_time_without_overshoot() -> None:
    tau = VEHICLE.brake_dead_time + VEHICLE.brake_build_up
    ctrl = LongitudinalController(LongitudinalConfig(), VEHICLE)
    log = _run(
        ctrl, PointMass(25.0), lambda t: 0.0 if t < 1.0 else (-4.0 if t < 3.0 else -7.0), 5.0
    )
    t, ax = log["t"], log["ax"]
    for start, end, demand in ((1.0, 3.0, 4.0), (3.0, 5.0, 7.0)):
        settled = (t >= start + tau + 0.5) & (t < end)
        assert np.all(np.abs(ax[settled] + demand) < 0.3)
        window = (t >= start) & (t < end)
        assert ax[window].min() > -(demand + 0.5)
    # no oscillation: once settled the deceleration creeps monotonically to the demand
    settled = (t >= 3.0 + tau + 0.5) & (t < 5.0)
    assert np.all(np.diff(ax[settled]) <= 1e-6)


@pytest.mark.req("CA-CTL-009")
def test_zero_target_holds_speed_against_resistance() -> None:
    ctrl = LongitudinalController(LongitudinalConfig(), VEHICLE)
    log = _run(ctrl, PointMass(25.0), lambda t: 0.0, 10.0)
    assert np.abs(log["v"] - 25.0).max() < 0.2
    assert np.all(log["brake"] == 0.0)


@pytest.mark.req("CA-CTL-010")
def test_friction_share_limits_braking() -> None:
    ctrl = LongitudinalController(LongitudinalConfig(), VEHICLE)
    log = _run(ctrl, PointMass(25.0), lambda t: -7.0, 3.0, ax_limit=3.0)
    assert log["ax"].min() >= -3.1
    assert log["ax"][-1] == pytest.approx(-3.0, abs=0.2)


@pytest.mark.req("CA-CTL-010")
def test_holds_at_rest_without_windup() -> None:
    """Braking to a stop holds the car; after a long hold, releasing drives off without a kick."""
    ctrl = LongitudinalController(LongitudinalConfig(), VEHICLE)
    car = PointMass(8.0)
    log = _run(ctrl, car, lambda t: -6.0, 6.0)
    at_rest = log["v"] == 0.0
    assert at_rest[-1]
    assert np.all(log["brake"][at_rest] > 0.0)
    assert np.all(log["torque"][at_rest] == 0.0)
    assert car.v == 0.0
    # the controller does not keep integrating the acceleration error while the car is held
    brake, torque = ctrl.step(car.ego(), 1.0, 9.0)
    assert brake == 0.0
    assert 0.0 < torque < 2.0 * VEHICLE.effective_mass * VEHICLE.wheel_radius


@pytest.mark.req("CA-CTL-008")
def test_saturated_brake_does_not_wind_up() -> None:
    """A demand beyond the brake's limit, then a small one: the small one is met promptly."""
    vehicle = replace(VEHICLE, max_brake_decel=5.0)
    ctrl = LongitudinalController(LongitudinalConfig(), vehicle)
    log = _run(ctrl, PointMass(30.0), lambda t: -9.0 if t < 2.5 else -2.0, 5.0)
    assert log["brake"].max() <= 5.0
    late = log["t"] >= 2.5 + vehicle.brake_dead_time + vehicle.brake_build_up + 0.5
    assert np.all(np.abs(log["ax"][late] + 2.0) < 0.3)


@pytest.mark.req("CA-CTL-012")
def test_bad_input_is_refused() -> None:
    ctrl = LongitudinalController(LongitudinalConfig(), VEHICLE)
    ego = PointMass(10.0).ego()
    with pytest.raises(ValueError, match="a_target"):
        ctrl.step(ego, float("nan"), 9.0)
    with pytest.raises(ValueError, match="ax_limit"):
        ctrl.step(ego, -1.0, -1.0)
    with pytest.raises(ValueError, match="LongitudinalConfig.dt"):
        LongitudinalConfig(dt=0.0)
    with pytest.raises(ValueError, match="VehicleConfig.mass"):
        VehicleConfig(mass=-1.0)
