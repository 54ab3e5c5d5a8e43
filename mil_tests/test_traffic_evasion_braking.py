"""Issue 14, "braking continues during an evasion": the planner can plan an evasion at the
decelerating speed (`PlannerConfig.brake_share` > 0; the paper profile keeps 0, see
DESIGN.md), and the controller then commands the plan's brake demand.

Expected values by hand: the friction circle's rest beside a lateral acceleration that grows at
the jerk limit, ``sqrt((mu g)^2 - (j t)^2)``, integrated in closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_fakes import FakePlanner, lead_at, make, simulate
from test_planner import ROAD, VEHICLE, _car, min_clearance

from common.constants import G
from controller.evasion_speed import braking_speed
from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.types import Mode, MotionClass, Plan, PlanResult
from mil.benchmarks.planner import ego_state


def circle_rest_integral(a: float, b: float, t: float) -> float:
    """Closed form of the integral of sqrt(a^2 - (b tau)^2) over tau in [0, t] (b t <= a)."""
    u = b * t
    return (0.5 * u * math.sqrt(a * a - u * u) + 0.5 * a * a * math.asin(u / a)) / b


def circle_rest_moment(a: float, b: float, t: float) -> float:
    """Closed form of the integral of tau sqrt(a^2 - (b tau)^2) over tau in [0, t]."""
    return (a**3 - (a * a - (b * t) ** 2) ** 1.5) / (3.0 * b * b)


@pytest.mark.req("TRF-016")
def test_evasion_speed_brakes_with_the_friction_circles_rest_after_the_delay():
    a_share, jerk = 0.8 * G, 10.0
    prof = braking_speed(
        25.0, 5.0, mu_g=G, since=0.0, a_share=a_share, jerk=jerk, share=1.0, delay=0.5,
        floor=10.0,
    )  # fmt: skip
    t_end = a_share / jerk  # 0.785 s: the lateral bound reaches the share, the demand ends
    assert prof.brake_demand(0.0) == pytest.approx(G)
    assert prof.brake_demand(0.5) == pytest.approx(math.sqrt(G**2 - 25.0))
    assert prof.brake_demand(t_end + 0.02) == 0.0
    assert prof.speed(0.5 - 0.01) == 25.0  # nothing before the delay
    lost = circle_rest_integral(G, jerk, t_end)  # the whole demand, acting 0.5 s later
    # sampled every 0.01 s: within a step of the demand (0.1 m/s)
    assert prof.speed(0.5 + t_end + 0.05) == pytest.approx(25.0 - lost, abs=0.1)
    assert prof.lowest == pytest.approx(25.0 - lost, abs=0.1)
    # the ego already braking at the full demand: no delay left
    now = braking_speed(
        25.0, 5.0, mu_g=G, since=0.0, a_share=a_share, jerk=jerk, share=1.0, delay=0.5,
        floor=10.0, a_now=G,
    )  # fmt: skip
    assert now.speed(0.3) == pytest.approx(25.0 - circle_rest_integral(G, jerk, 0.3), abs=0.02)
    # half way through the build-up nothing more is planned beyond its end
    late = braking_speed(
        25.0, 5.0, mu_g=G, since=t_end, a_share=a_share, jerk=jerk, share=1.0, delay=0.5,
        floor=10.0,
    )  # fmt: skip
    assert late.lowest == 25.0 and late.brake_demand(0.0) == 0.0


@pytest.mark.req("TRF-016")
def test_planner_plans_the_evasion_at_the_decelerating_speed():
    targets = (_car(1, 40.0, 0.0, 0.0, 0.0, MotionClass.STATIONARY),)
    ego = ego_state(25.0, VEHICLE)
    held = EvasionPlannerQP(PlannerConfig(), VEHICLE).plan(ego, targets, ROAD)
    braked = EvasionPlannerQP(PlannerConfig(brake_share=1.0), VEHICLE).plan(ego, targets, ROAD)
    assert held.feasible and braked.feasible, (held.reason, braked.reason)
    assert held.plan.ax is None or not np.any(held.plan.ax)
    plan = braked.plan
    assert plan.ax[0] == pytest.approx(-G)  # the full circle while the lateral build-up is 0
    # x(t) covers the closed-form travel: 25 m/s for 5 s less what the braking takes off, the
    # demand d(u) of u = 0..t_end acting from 0.5 + u on: the integral of d(u) (4.5 - u)
    t_end = 0.8 * G / 10.0
    lost = 4.5 * circle_rest_integral(G, 10.0, t_end) - circle_rest_moment(G, 10.0, t_end)
    assert plan.x[-1] - plan.x[0] == pytest.approx(25.0 * 5.0 - lost, abs=0.4)
    # the stopped car's hazard window covers both the speed held and the braking
    (t0h, t1h, _), (t0b, t1b, _) = held.plan.hazard_windows[0], plan.hazard_windows[0]
    assert t0b <= t0h + 1e-9 and t1b > t1h
    assert min_clearance(plan, targets) >= 0.5


class BrakingLaneChange(FakePlanner):
    """The fake lane change with a brake demand of 5 m/s^2 over its first second (samples every
    0.1 s, so the demand falls to 0 between 0.9 and 1.0 s)."""

    def plan(self, ego, targets, road) -> PlanResult:
        result = super().plan(ego, targets, road)
        if not result.feasible:
            return result
        p = result.plan
        ax = np.where(p.t - p.t[0] < 1.0, -5.0, 0.0)
        return PlanResult(True, result.reason, Plan(**{**p.__dict__, "ax": ax}))


@pytest.mark.req("TRF-016")
def test_controller_commands_the_plans_brake_demand_while_steering():
    controller, planner, lateral, longitudinal = make(BrakingLaneChange())
    run = simulate(controller, [lead_at(30.0, 0.0)], 20.0, 1.5, lateral=lateral)
    k = run.first(Mode.STEER)
    t0 = run.t[k]
    steer = [i for i in range(k, len(run.t)) if run.diagnostics[i].mode is Mode.STEER]
    early = [run.commands[i].brake_decel for i in steer if run.t[i] - t0 < 0.89]
    late = [run.commands[i].brake_decel for i in steer if run.t[i] - t0 > 1.01]
    assert early and all(b == pytest.approx(5.0) for b in early)
    assert late and all(b == 0.0 for b in late)
