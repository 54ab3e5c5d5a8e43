"""Issue 14 acceptance 3: fakes drive the controller's state machine through every new transition.

A planner fake fails on the n-th replan (and, by choice, also on a fresh plan); a sensor-level
fake adds an object in the target lane in the middle of a manoeuvre, and another takes the
threat away. The ego is the kinematic one of `test_controller_core` (brake after tau1, built up
over tau2, ideal path tracking). Expected distances come from eq. 1 by hand: braking at 7 m/s^2
after the equivalent dead time tau1 + tau2/2 = 0.5 s stops in ``0.5 v + v^2 / 14``.
"""

from __future__ import annotations

import pytest
from controller_fakes import (
    Actor,
    FakePlanner,
    lead_at,
    make,
    second_car_revealed,
    simulate,
    stop_at_7,
)

from controller.decision import DecisionConfig, DecisionStateMachine, assess_risk
from controller.types import DriverInput, Mode, MotionClass, ObjectClass, PlanResult, Target


class FailsOnReplan(FakePlanner):
    """Plans the fake lane change; the n-th replan (and every later one) finds no path, and a
    fresh plan after it succeeds only when `fresh` is set."""

    def __init__(self, n: int, fresh: bool) -> None:
        super().__init__(True)
        self.n, self.fresh, self.replans, self.failed = n, fresh, 0, False

    def plan(self, ego, targets, road) -> PlanResult:
        if self.failed and not self.fresh:
            self.calls.append((ego.t, targets))
            return PlanResult(False, "fake: no fresh path")
        return super().plan(ego, targets, road)

    def replan(self, ego, targets, road, previous) -> PlanResult:
        self.replans += 1
        if self.replans >= self.n:
            self.failed = True
            return PlanResult(False, f"fake: replan {self.replans} fails")
        return PlanResult(True, "fake replan", previous)


class BlockedWhenTargetLaneTaken(FakePlanner):
    """Plans and replans the fake lane change while no target is in the left lane."""

    def plan(self, ego, targets, road) -> PlanResult:
        if any(t.y > 0.5 * road.lane_width for t in targets):
            self.calls.append((ego.t, targets))
            return PlanResult(False, "fake: the target lane is taken")
        return super().plan(ego, targets, road)

    def replan(self, ego, targets, road, previous) -> PlanResult:
        return self.plan(ego, targets, road)


def reasons(run) -> list[str]:
    return [d.reason for d in run.diagnostics]


@pytest.mark.req("TRF-003")
def test_critical_risk_brakes_when_braking_at_a_max_avoids():
    # 20 m/s, a stopped car 42 m ahead: inside L_s (44.9 m) but beyond the stop at 7 (38.6 m)
    assert stop_at_7(20.0) + 1.0 < 42.0
    controller, planner, lateral, _ = make()
    run = simulate(controller, [lead_at(42.0, 0.0)], 20.0, 6.0, lateral=lateral)
    assert run.sequence() == [Mode.FULL_BRAKE] and not planner.calls
    assert min(run.gaps) > 0.0


@pytest.mark.req("TRF-003")
def test_critical_risk_steers_when_braking_cannot_avoid():
    controller, planner, lateral, _ = make()
    run = simulate(controller, [lead_at(stop_at_7(20.0) - 4.0, 0.0)], 20.0, 1.0, lateral=lateral)
    assert run.sequence()[0] is Mode.STEER
    assert planner.calls[0][0] == run.t[run.first(Mode.STEER)]  # asked when steering began


@pytest.mark.req("TRF-004")
@pytest.mark.parametrize("n", [1, 3])
def test_failed_replan_without_a_fresh_path_brakes_pre_crash(n):
    controller, planner, lateral, longitudinal = make(FailsOnReplan(n, fresh=False))
    run = simulate(controller, [lead_at(stop_at_7(20.0) - 8.0, 0.0)], 20.0, 2.0, lateral=lateral)
    seq = run.sequence()
    assert seq[0] is Mode.STEER and seq[1] in (Mode.PRECRASH, Mode.FULL_BRAKE), seq
    k = run.first(seq[1])
    # the switch happens at the n-th replan (every 0.1 s after the evasion started)
    assert run.t[k] == pytest.approx(run.t[run.first(Mode.STEER)] + 0.1 * n, abs=0.011)
    assert "replan failed" in reasons(run)[k]
    assert run.commands[k + 1].brake_decel > 0.0


@pytest.mark.req("TRF-004")
def test_failed_replan_takes_a_fresh_evasion_when_there_is_one():
    controller, planner, lateral, _ = make(FailsOnReplan(2, fresh=True))
    run = simulate(controller, [lead_at(stop_at_7(20.0) - 8.0, 0.0)], 20.0, 0.6, lateral=lateral)
    assert run.sequence() == [Mode.STEER]
    fresh = [r for r in reasons(run) if r.startswith("replan failed: evasive path")]
    assert len(fresh) >= 1 and len(planner.calls) >= 2  # the first plan and a fresh one


@pytest.mark.req("TRF-005")
def test_object_in_the_target_lane_mid_manoeuvre_ends_the_evasion():
    run = second_car_revealed(BlockedWhenTargetLaneTaken())
    seq = run.sequence()
    assert seq[0] is Mode.STEER and seq[1] in (Mode.PRECRASH, Mode.FULL_BRAKE), seq
    k = run.first(seq[1])
    # confirmed after confirm_hits updates, then the next replan (0.1 s period) fails
    assert 0.5 < run.t[k] <= 0.5 + 0.03 + 0.1 + 1e-9


@pytest.mark.req("TRF-006")
def test_steering_ends_when_the_threat_has_gone():
    # the obstacle stops being reported at 0.4 s; its track coasts for max_coast_time (0.5 s)
    obstacle = lead_at(stop_at_7(20.0) - 8.0, 0.0)
    obstacle = Actor(**{**obstacle.__dict__, "visible_until": 0.4})
    controller, _, lateral, _ = make(FakePlanner())
    run = simulate(controller, [obstacle], 20.0, 2.0, lateral=lateral)
    assert run.sequence()[:2] == [Mode.STEER, Mode.NORMAL]
    start = run.first(Mode.STEER)
    k = start + run.modes()[start:].index(Mode.NORMAL)
    assert "threat gone" in reasons(run)[k]
    # track deleted after 0.5 s of coasting, then threat_gone_time (0.2 s)
    assert 0.4 + 0.5 <= run.t[k] <= 0.4 + 0.5 + 0.2 + 0.03


def braking_lead(gap: float, v: float, ax: float) -> Target:
    """A lead in the ego lane, its braking known (EMERGENCY_BRAKING, no uncertainty)."""
    return Target(
        track_id=1, x=gap + 2.25, y=0.0, vx=v, vy=0.0, ax=ax, ay=0.0, length=4.5, width=1.9,
        heading=0.0, cls=ObjectClass.CAR, motion=MotionClass.EMERGENCY_BRAKING, gap=gap,
    )  # fmt: skip


class CountingPlanner:
    def __init__(self, feasible: bool) -> None:
        self.feasible, self.calls = feasible, 0

    def __call__(self) -> PlanResult:
        self.calls += 1
        return PlanResult(self.feasible, f"fake: {self.feasible}")


@pytest.mark.req("TRF-004")
@pytest.mark.parametrize("feasible, mode", [(True, Mode.STEER), (False, Mode.PRECRASH)])
def test_full_braking_asks_for_an_evasion_when_even_the_friction_limit_collides(feasible, mode):
    cfg, machine, driver = DecisionConfig(), DecisionStateMachine(DecisionConfig()), DriverInput()
    planner = CountingPlanner(feasible)
    # ego 20 m/s, lead 10 m/s 20 m ahead braking gently: braking at 7 avoids (closing 10 m/s:
    # 0.5 s x 10 + 100/14 = 12.1 m < 20 m), so critical risk brakes
    risk = assess_risk([braking_lead(20.0, 10.0, -1.0)], 20.0, 1.0, cfg)
    assert machine.step(0.0, risk, driver, 20.0, False, planner).mode is Mode.FULL_BRAKE
    # it now brakes at 10 m/s^2 and stops 5 m on, 25 m away; the ego at 20 m/s needs
    # 0.5 s x 20 + 400 / (2 x 9.81) = 30.4 m even at the friction limit: only an evasion is left
    risk = assess_risk([braking_lead(20.0, 10.0, -10.0)], 20.0, 1.0, cfg)
    decision = machine.step(0.01, risk, driver, 20.0, False, planner)
    assert decision.mode is mode and planner.calls == 1
    assert "friction limit collides" in decision.reason


@pytest.mark.req("TRF-004")
def test_braking_at_a_min_goes_to_full_braking_when_even_a_max_would_not_avoid():
    cfg, machine, driver = DecisionConfig(), DecisionStateMachine(DecisionConfig()), DriverInput()
    planner = CountingPlanner(True)
    # ego 25 m/s, lead 20 m/s 30 m ahead: inside L_b (0.5 x 5 + (625 - 400)/8 + 7.5 = 38.1 m),
    # beyond L_s (0.5 x 5 + 225/14 + 7.5 = 26.1 m): braking at a_min
    steady = braking_lead(30.0, 20.0, 0.0)
    steady = Target(**{**steady.__dict__, "motion": MotionClass.SAME_DIRECTION})
    risk = assess_risk([steady], 25.0, 1.0, cfg)
    assert machine.step(0.0, risk, driver, 25.0, False, planner).mode is Mode.BRAKE
    # the lead brakes at 9 m/s^2 (stops in 22.2 m): braking at 7 from 25 m/s needs 12.5 + 44.6 m
    risk = assess_risk([braking_lead(30.0, 20.0, -9.0)], 25.0, 1.0, cfg)
    decision = machine.step(0.01, risk, driver, 25.0, False, planner)
    assert decision.mode is Mode.FULL_BRAKE and planner.calls == 0
