"""Issue 14, braking during the evasion around stopped cars (`brake_share_stationary`, TRF-031).

Expected values by hand: at the evasion's start the lateral build-up is 0, so the friction
circle's rest is the whole mu g (1.0 x 9.81 m/s^2 on ROAD), times the share that applies.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_planner import ROAD, VEHICLE, _car

from common.constants import G
from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.types import MotionClass
from mil.benchmarks.planner import ego_state
from mil.controller_files import load_profile

STOPPED = _car(1, 40.0, 0.0, 0.0, 0.0, MotionClass.STATIONARY)
SLOW = _car(2, 40.0, 0.0, 5.0, 0.0, MotionClass.SAME_DIRECTION)  # 20 m/s slower, same lane


def _plan(cfg: PlannerConfig, targets):
    result = EvasionPlannerQP(cfg, VEHICLE).plan(ego_state(25.0, VEHICLE), targets, ROAD)
    assert result.feasible, result.reason
    return result.plan


def _braking(plan) -> bool:
    return plan.ax is not None and bool(np.any(plan.ax))


@pytest.mark.req("TRF-031")
def test_evasion_around_a_stopped_car_brakes_with_the_stationary_share():
    plan = _plan(PlannerConfig(brake_share_stationary=1.0), (STOPPED,))
    assert plan.ax[0] == pytest.approx(-1.0 * G)
    # the larger share applies
    plan = _plan(PlannerConfig(brake_share=0.3, brake_share_stationary=0.6), (STOPPED,))
    assert plan.ax[0] == pytest.approx(-0.6 * G)


@pytest.mark.req("TRF-031")
def test_evasion_around_a_moving_car_keeps_brake_share():
    assert not _braking(_plan(PlannerConfig(brake_share_stationary=1.0), (SLOW,)))
    # one moving target among stopped ones is enough
    mixed = (STOPPED, _car(3, 60.0, 3.5, 5.0, 0.0, MotionClass.SAME_DIRECTION))
    assert not _braking(_plan(PlannerConfig(brake_share_stationary=1.0), mixed))
    plan = _plan(PlannerConfig(brake_share=0.3, brake_share_stationary=1.0), (SLOW,))
    assert plan.ax[0] == pytest.approx(-0.3 * G)


@pytest.mark.req("TRF-031")
def test_paper_profile_brakes_around_stopped_cars_only_with_the_braking_model():
    cfg = load_profile("paper")
    assert cfg.planner.brake_share == 0.0 and cfg.planner.brake_share_stationary == 1.0
    assert cfg.lateral.braking_model and cfg.lateral.cg_height > 0.0


@pytest.mark.req("TRF-031")
def test_negative_stationary_share_is_refused():
    with pytest.raises(ValueError, match="brake_share_stationary"):
        PlannerConfig(brake_share_stationary=-0.1)
