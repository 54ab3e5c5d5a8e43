"""Issue 14, re-assessment every cycle (second-object runs worse than braking): the held evasion
is checked against every track every cycle (`recheck_every_cycle`), a car revealed in the target
lane gives it up in the cycle it is tracked rather than at the next replan, and an evasion
begun with every track stopped brakes with the full demand from its first cycle
(`evasion_brake_stationary`).

The ego is the kinematic one of `controller_fakes` (brake after tau1, built up over tau2, ideal
path tracking). Times by hand: a track is reported after `confirm_hits` updates, one per 0.01 s
cycle; the fake lane change is replanned every `replan_period` (0.1 s) after it starts.
"""

from __future__ import annotations

import dataclasses

import pytest
from controller_fakes import (
    DT,
    ROAD,
    Actor,
    FakePlanner,
    FakeReplanner,
    lead_at,
    make,
    simulate,
    stop_at_7,
)

from controller.decision import DecisionConfig
from controller.tracking import TrackingConfig
from controller.types import Mode

RECHECK = DecisionConfig(recheck_every_cycle=True)
STOPPED_BRAKING = DecisionConfig(evasion_brake_stationary=True)
CONFIRM = (TrackingConfig().confirm_hits - 1) * DT  # from the first report to the track


def revealed_between_replans(decision: DecisionConfig):
    """20 m/s on a car stopped 8 m inside its 7 m/s^2 stopping distance; a second stopped car
    in the left lane 15 m beyond it is reported from 0.55 s on, its track confirmed at 0.57 s,
    between the evasion's replans at 0.52 and 0.62 s. The planner continues its plan on every
    replan, so only the controller's own check of the plan can give it up."""
    obstacle = lead_at(stop_at_7(20.0) - 8.0, 0.0)
    second = Actor(id=9, x=obstacle.x + 15.0, y=3.5, speed=0.0, visible_from=0.55)
    controller, planner, lateral, _ = make(FakeReplanner(), decision)
    run = simulate(controller, [obstacle, second], 20.0, 1.0, lateral=lateral)
    return run, planner


@pytest.mark.req("TRF-050")
def test_a_car_revealed_in_the_target_lane_ends_the_evasion_in_the_cycle_it_is_tracked():
    run, planner = revealed_between_replans(RECHECK)
    seq = run.sequence()
    assert seq[0] is Mode.STEER and seq[1] in (Mode.PRECRASH, Mode.FULL_BRAKE), seq
    start, k = run.first(Mode.STEER), run.first(seq[1])
    assert round(run.t[start], 2) == pytest.approx(0.02)  # the first track after two cycles
    tracked = 0.55 + CONFIRM
    assert run.t[k] == pytest.approx(tracked, abs=1e-9)  # the same cycle, not at 0.62 s
    assert "predicted clearance" in run.diagnostics[k].reason
    assert planner.replans[-1] == pytest.approx(tracked)  # replanned at once, then given up
    assert run.commands[k].brake_decel > 0.0


@pytest.mark.req("TRF-050")
def test_without_the_recheck_the_revealed_car_waits_for_the_next_replan():
    run, _ = revealed_between_replans(DecisionConfig())
    seq = run.sequence()
    k = run.first(seq[1])
    assert seq[0] is Mode.STEER and run.t[k] == pytest.approx(0.62, abs=1e-9)


@pytest.mark.req("TRF-050")
def test_the_recheck_leaves_an_evasion_alone_while_its_clearance_holds():
    # the second car in the left lane, but 60 m beyond the first: the lane change passes it
    obstacle = lead_at(stop_at_7(20.0) - 8.0, 0.0)
    far = Actor(id=9, x=obstacle.x + 200.0, y=3.5, speed=0.0, visible_from=0.55)
    controller, planner, lateral, _ = make(FakeReplanner(), RECHECK)
    run = simulate(controller, [obstacle, far], 20.0, 1.0, lateral=lateral)
    assert set(run.modes()[run.first(Mode.STEER) :]) == {Mode.STEER}
    # replans only at the period: 0.12, 0.22, ... 0.92 s
    assert len(planner.replans) == 9
    assert planner.replans == pytest.approx([0.02 + 0.1 * i for i in range(1, 10)])


@pytest.mark.req("TRF-051")
def test_an_evasion_around_stopped_cars_brakes_with_the_full_demand_from_its_start():
    # the fake's lane change keeps the speed (no brake demand): the braking is the controller's
    controller, _, lateral, longitudinal = make(FakePlanner(), STOPPED_BRAKING)
    run = simulate(controller, [lead_at(stop_at_7(20.0) - 4.0, 0.0)], 20.0, 1.0, lateral=lateral)
    start = run.first(Mode.STEER)
    assert set(run.modes()[start:]) == {Mode.STEER}
    full = STOPPED_BRAKING.full_demand  # the brake system's whole range (15 m/s^2)
    for k in range(start, len(run.t)):
        assert run.diagnostics[k].a_target == -full
        assert run.commands[k].brake_decel == full
    # the demand acts after tau1 (0.35 s), then at >= 5 m/s^2 for >= 0.3 s: > 1.5 m/s off
    assert run.ego[-1].vx < 20.0 - 1.5


@pytest.mark.req("TRF-051")
def test_the_evasion_does_not_brake_so_around_a_moving_car_or_without_the_key():
    moving = lead_at(stop_at_7(20.0) - 4.0 - 10.0, 2.0)  # 2 m/s, closing
    for decision, actor in (
        (STOPPED_BRAKING, moving),
        (DecisionConfig(), lead_at(stop_at_7(20.0) - 4.0, 0.0)),
    ):
        controller, _, lateral, _ = make(FakePlanner(), decision)
        run = simulate(controller, [actor], 20.0, 0.6, lateral=lateral)
        start = run.first(Mode.STEER)
        assert all(run.commands[k].brake_decel == 0.0 for k in range(start, len(run.t)))


@pytest.mark.req("TRF-051")
def test_the_full_braking_evasion_releases_a_brake_delay_before_the_floor_and_stays_off():
    controller, _, lateral, _ = make(FakePlanner(), STOPPED_BRAKING)
    run = simulate(controller, [lead_at(stop_at_7(20.0) - 4.0, 0.0)], 20.0, 3.0, lateral=lateral)
    start = run.first(Mode.STEER)
    steering = [k for k in range(start, len(run.t)) if run.modes()[k] is Mode.STEER]
    assert steering == list(range(start, steering[-1] + 1)) and run.t[steering[-1]] > 1.5
    cfg, full = STOPPED_BRAKING, STOPPED_BRAKING.full_demand
    delay = cfg.tau1 + 0.5 * cfg.tau2  # 0.5 s
    braking = [run.commands[k].brake_decel == full for k in steering]
    end = start + braking.index(False)
    assert all(braking[: end - start]) and not any(braking[end - start :])  # released once
    ego = run.ego[end]  # the speed a brake delay ahead at the present deceleration: the floor
    assert ego.vx + ego.ax * delay <= cfg.evasion_brake_floor
    before = run.ego[end - 1]
    assert before.vx + before.ax * delay > cfg.evasion_brake_floor
    assert ego.vx > cfg.evasion_brake_floor  # released ahead of the floor, not at it


@pytest.mark.req("TRF-051")
def test_no_full_braking_evasion_on_a_road_estimated_slippery():
    # mu 0.5 estimated: below evasion_brake_mu_min (0.7), the evasion keeps the plan's braking
    slippery = dataclasses.replace(ROAD, mu_estimate=0.5)
    assert slippery.mu_estimate < STOPPED_BRAKING.evasion_brake_mu_min
    controller, _, lateral, _ = make(FakePlanner(), STOPPED_BRAKING)
    run = simulate(
        controller, [lead_at(stop_at_7(20.0) - 4.0, 0.0)], 20.0, 0.6, road=slippery, lateral=lateral
    )
    start = run.first(Mode.STEER)
    assert all(run.commands[k].brake_decel == 0.0 for k in range(start, len(run.t)))
