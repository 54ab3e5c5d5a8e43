"""The `limit` profile's online last-point test (`controller.last_point`) against physics."""

from __future__ import annotations

import math

import pytest
from controller_fakes import stopped_car

from common.constants import G
from controller.decision import DecisionConfig, RiskLevel, assess_risk
from controller.last_point import advanced, last_point, with_last_point
from controller.types import EgoState, MotionClass, ObjectClass, Target

V, MU = 20.0, 1.0
CFG = DecisionConfig(last_point_lookahead=0.1, a_max=10.0, brake_margin=1.0)
LATERAL = (0.0, 0.925 + CFG.corridor_margin)


def _stopping_distance(v: float, decel: float, tau1: float, tau2: float) -> float:
    """Dead time at v, a linear build-up to `decel` over tau2, then constant `decel` to rest."""
    build = v * tau2 - decel * tau2**2 / 6.0
    v_after = v - 0.5 * decel * tau2
    return v * tau1 + build + v_after**2 / (2.0 * decel)


def _ego() -> EgoState:
    return EgoState(0.0, 0.0, 0.0, 0.0, V, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


AHEAD = 4.45  # m, centre beyond the near face here: half the car plus the ego CG to bumper 2.2


class _Planner:
    """Stands in for the planner: records what it was asked and answers as told."""

    def __init__(self, feasible: bool) -> None:
        self.feasible = feasible
        self.asked: list[tuple[EgoState, float]] = []

    def __call__(self, ego: EgoState, dt: float) -> bool:
        self.asked.append((ego, dt))
        return self.feasible


def _need() -> float:
    """The gap braking at mu*g needs, from one look-ahead later, to stop `brake_margin` short."""
    stop = _stopping_distance(V, MU * G, CFG.tau1, CFG.tau2)
    return stop + V * CFG.last_point_lookahead + CFG.brake_margin


@pytest.mark.req("LIM-004")
def test_braking_that_can_wait_neither_asks_the_planner_nor_acts() -> None:
    planner = _Planner(False)
    target = stopped_car(_need() + 0.3, AHEAD)  # 0.3 m beyond the last point to brake
    now = assess_risk([target], V, MU, CFG, 0.0, LATERAL).limit_gap
    point = last_point([target], _ego(), V, MU, CFG, 0.0, LATERAL, now, planner)
    assert planner.asked == [] and not point.act_now
    # the prediction integrates the build-up on a 20 ms grid (left sums): up to 0.25 m short
    assert CFG.brake_margin + 0.05 <= point.brake_gap <= CFG.brake_margin + 0.3
    risk = assess_risk([target], V, MU, CFG, 0.0, LATERAL)
    assert risk.level is RiskLevel.CRITICAL  # the fixed distances would act already
    assert with_last_point(risk, [target], V, CFG, 0.0, point).level <= RiskLevel.WARNING


@pytest.mark.req("LIM-004")
def test_just_past_the_last_point_to_brake_it_brakes_without_asking_the_planner() -> None:
    # braking is preferred where it avoids (issue 14; R152 asks for braking): 0.3 m inside the
    # last point to brake, braking from now still stops about V * look-ahead = 2 m further back
    planner = _Planner(True)
    target = stopped_car(_need() - 0.3, AHEAD)
    risk = assess_risk([target], V, MU, CFG, 0.0, LATERAL)
    # 2 m - 0.3 m beyond the margin, less up to 0.3 m of the prediction's left sums (above)
    expected = CFG.brake_margin + V * CFG.last_point_lookahead - 0.3
    assert expected - 0.3 <= risk.limit_gap <= expected
    point = last_point([target], _ego(), V, MU, CFG, 0.0, LATERAL, risk.limit_gap, planner)
    assert planner.asked == [] and point.act_now and point.brake_now_avoids
    later = with_last_point(risk, [target], V, CFG, 0.0, point)
    assert later.level is RiskLevel.CRITICAL and later.braking_avoids(CFG.brake_margin)


@pytest.mark.req("LIM-004")
def test_where_braking_from_now_cannot_avoid_the_planner_decides_from_the_later_state() -> None:
    # V * look-ahead + 0.3 m inside the last point to brake: braking from now misses the margin
    target = stopped_car(_need() - V * CFG.last_point_lookahead - 0.3, AHEAD)
    for feasible in (True, False):
        planner = _Planner(feasible)
        risk = assess_risk([target], V, MU, CFG, 0.0, LATERAL)
        assert risk.limit_gap < CFG.brake_margin
        point = last_point([target], _ego(), V, MU, CFG, 0.0, LATERAL, risk.limit_gap, planner)
        ((later, dt),) = planner.asked
        assert dt == CFG.last_point_lookahead
        assert later.t == pytest.approx(0.1) and later.x == pytest.approx(V * 0.1)
        assert point.act_now is (not feasible)
        risk = with_last_point(risk, [target], V, CFG, 0.0, point)
        assert (risk.level is RiskLevel.CRITICAL) is (not feasible)
        assert risk.level >= RiskLevel.WARNING  # the warning stays


@pytest.mark.req("LIM-004")
def test_a_later_target_has_closed_by_the_relative_speed() -> None:
    lead = Target(
        2, 50.0, 0.5, 8.0, 0.1, 0.0, 0.0, 4.5, 1.9, 0.0, ObjectClass.CAR,
        MotionClass.SAME_DIRECTION, 45.0,
    )  # fmt: skip
    moved = advanced(lead, V, 0.5)
    assert (moved.x, moved.y, moved.gap) == pytest.approx((54.0, 0.55, 45.0 - 6.0))


@pytest.mark.req("LIM-004")
def test_the_profile_key_is_off_in_paper_and_r152() -> None:
    from mil.controller_files import load_profile

    assert load_profile("paper").decision.last_point_lookahead == 0.0
    assert load_profile("r152").decision.last_point_lookahead == 0.0
    limit = load_profile("limit")
    assert limit.decision.last_point_lookahead > 0.0
    # a 0.1 s look-ahead is 2 m at 20 m/s: the acceptance's 0.2 s leaves room for the cycle
    assert limit.decision.last_point_lookahead <= 0.2
    assert math.isclose(limit.decision.a_min, load_profile("r152").decision.a_min)
