"""The `limit` profile's values, the planner's actuator jerk bound and the MPC's friction input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from motion_scaffold import SingleTrack

from common.constants import G
from controller.lateral_mpc import LateralMpc
from controller.planner import EvasionPlannerQP
from mil.controller_files import load_controller_vehicle, load_profile
from mil.scripted_plans import lane_change_plan

LIMIT = load_profile("limit")


def _understeer(veh) -> float:
    """K of the linear single-track model, rad per m/s^2 (Gillespie: m/L (lr/Cf - lf/Cr))."""
    return veh.mass / (veh.lf + veh.lr) * (veh.lr / veh.cf - veh.lf / veh.cr)


@pytest.mark.req("LIM-003")
def test_limit_profile_values_follow_the_friction_and_the_actuator() -> None:
    paper, r152 = load_profile("paper"), load_profile("r152")
    assert 0.85 <= LIMIT.planner.ay_share <= 0.9
    assert not LIMIT.planner.ay_cg_room and paper.planner.ay_cg_room
    assert LIMIT.decision.a_max >= G  # eq. 4 caps it at mu*g: the friction limit itself
    assert LIMIT.decision.a_min == r152.decision.a_min
    assert LIMIT.decision.t_driver == r152.decision.t_driver
    assert LIMIT.lateral.friction_slip_share > 0.0
    for off in (paper, r152):
        assert off.planner.jerk_rate_share == 0.0
        assert off.lateral.friction_slip_share == 0.0
        assert off.decision.last_point_lookahead == 0.0
    # the rate limit it is scaled from is the plant's, as identified (variables.csv: 0.6 rad/s)
    assert LIMIT.vehicle.steering_rate_limit == pytest.approx(0.6, rel=1e-6)


@pytest.mark.req("LIM-003")
def test_planner_jerk_bound_is_the_actuators_steady_state_jerk() -> None:
    veh = load_controller_vehicle()
    planner = EvasionPlannerQP(LIMIT.planner, veh)
    v = 25.0
    # steady cornering: a_y = v^2 delta / (L + K v^2), so d(a_y)/dt = v^2 / (L + K v^2) * rate
    by_hand = v**2 / (veh.lf + veh.lr + _understeer(veh) * v**2) * veh.steering_rate_limit
    assert planner._jerk_limit(v) == pytest.approx(LIMIT.planner.jerk_rate_share * by_hand)
    assert planner._jerk_limit(2.0) == LIMIT.planner.jerk_max  # never below the comfort value
    paper = EvasionPlannerQP(load_profile("paper").planner, veh)
    assert paper._jerk_limit(v) == load_profile("paper").planner.jerk_max


def _follow(mpc: LateralMpc, car: SingleTrack, plan, mu: float | None, duration: float):
    """(road-wheel command, front axle's direction of travel, body slip, yaw) per cycle."""
    veh, rows = mpc.vehicle, []
    while car.t < duration - 1e-9:
        ego = car.ego()
        out = mpc.step(ego, plan, mu)
        travel = math.atan2(ego.vy + veh.lf * ego.yaw_rate, ego.vx)
        road_wheel = out.steering_wheel_angle / veh.steering_ratio
        rows.append((road_wheel, travel, math.atan2(car.vy, car.vx), car.yaw))
        car.step(out.steering_wheel_angle, 0.01)
    return np.array(rows)


@pytest.mark.req("LIM-005")
@pytest.mark.parametrize(("mu", "v", "ay"), [(0.3, 20.0, 6.0), (1.0, 25.0, 12.0)])
def test_mpc_holds_the_front_slip_the_friction_allows_and_does_not_spin(mu, v, ay) -> None:
    veh = replace(LIMIT.vehicle, steering_rate_limit=0.6)
    car = SingleTrack.like(veh, mu=mu, vx=v)
    plan = lane_change_plan(v, 3.5, ay, 0.0).plan  # asks more than the road gives
    rows = _follow(LateralMpc(LIMIT.lateral, veh), car, plan, mu, 7.0)
    # the front axle's share of the weight at mu*g over the cornering stiffness: the linear
    # model's front slip angle at the friction limit
    slip = veh.mass * mu * G * veh.lr / ((veh.lf + veh.lr) * veh.cf)
    front_slip = rows[:, 0] - rows[:, 1]
    assert np.max(np.abs(front_slip)) <= LIMIT.lateral.friction_slip_share * slip + 1e-9
    assert np.max(np.abs(front_slip)) >= 0.95 * LIMIT.lateral.friction_slip_share * slip
    assert np.degrees(np.max(np.abs(rows[:, 2]))) < 6.5
    assert abs(rows[-1, 3]) < 0.05  # heading back along the road: no spin
    assert abs(car.y - 3.5) < 0.2  # and in the target lane


@pytest.mark.req("LIM-005")
def test_without_the_friction_input_the_same_path_spins_the_car() -> None:
    veh = replace(LIMIT.vehicle, steering_rate_limit=0.6)
    car = SingleTrack.like(veh, mu=0.3, vx=20.0)
    plan = lane_change_plan(20.0, 3.5, 6.0, 0.0).plan
    rows = _follow(LateralMpc(LIMIT.lateral, veh), car, plan, None, 7.0)
    assert np.degrees(np.max(np.abs(rows[:, 2]))) > 20.0
