"""Target selection: predicted ego corridor against predicted objects; motion classes; gaps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.decision import DecisionConfig
from controller.targets import TargetSelector
from controller.tracking import TrackEstimate
from controller.types import EgoState, MotionClass, ObjectClass
from controller.vehicle import VehicleConfig

VEHICLE = VehicleConfig()


def ego(speed: float, y: float = 0.0) -> EgoState:
    """Ego with its front bumper at x = 0."""
    return EgoState(
        t=0.0, x=-VEHICLE.cg_to_front, y=y, yaw=0.0, vx=speed, vy=0.0, yaw_rate=0.0, ax=0.0,
        ay=0.0, road_wheel_angle=0.0, steering_wheel_angle=0.0,
    )  # fmt: skip


def track(
    track_id: int, x: float, y: float, vx: float = 0.0, vy: float = 0.0, ax: float = 0.0,
    length: float = 4.5, width: float = 1.9, heading: float = 0.0,
    cls: ObjectClass = ObjectClass.CAR,
) -> TrackEstimate:  # fmt: skip
    return TrackEstimate(
        track_id=track_id, sensor_id=track_id, x=x, y=y, vx=vx, vy=vy, ax=ax, ay=0.0,
        length=length, width=width, heading=heading, cls=cls, age=1.0, coast_time=0.0,
        manoeuvre_probability=0.0, cov=np.eye(6),
    )  # fmt: skip


def pedestrian(track_id: int, gap: float, y: float, vx: float = 0.0, vy: float = 1.4):
    """A 0.4 m x 0.6 m pedestrian (length along her walking direction) facing +y."""
    return track(
        track_id, gap + 0.3, y, vx=vx, vy=vy, length=0.4, width=0.6, heading=math.pi / 2,
        cls=ObjectClass.PEDESTRIAN,
    )  # fmt: skip


def threat_ids(tracks, speed: float = 22.2) -> list[int]:
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    return [th.target.track_id for th in selector.select(tracks, ego(speed)).threats]


@pytest.mark.req("CA-DEC-001")
def test_pedestrian_walking_towards_the_lane_is_selected_before_she_enters_it():
    walker = pedestrian(1, gap=30.0, y=-2.0)
    band = 0.5 * VEHICLE.width + DecisionConfig().corridor_margin
    assert walker.y + 0.3 < -band  # she is outside the ego corridor now
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    (threat,) = selector.select([walker], ego(22.2)).threats
    assert threat.target.motion is MotionClass.CROSSING
    assert threat.target.gap == pytest.approx(30.0)
    assert 1.0 < threat.time_to_conflict < 30.0 / 22.2 + 0.1


@pytest.mark.req("CA-DEC-001")
def test_pedestrians_who_do_not_meet_the_ego_are_not_selected():
    along_kerb = pedestrian(1, gap=30.0, y=-2.5, vx=1.4, vy=0.0)
    far_walker = pedestrian(2, gap=100.0, y=-2.0)  # she has crossed long before the ego arrives
    away = pedestrian(3, gap=30.0, y=-2.0, vy=-1.4)  # walking away from the lane
    assert threat_ids([along_kerb, far_walker, away]) == []
    assert threat_ids([pedestrian(4, gap=55.0, y=-2.0)]) == [4]  # Table 3's low-risk detection


@pytest.mark.req("CA-DEC-001")
@pytest.mark.parametrize("vx", [10.0, 22.2, 30.0])
@pytest.mark.parametrize("x", [-2.0, 20.0, 60.0])
def test_car_in_the_next_lane_is_not_a_threat(x, vx):
    assert threat_ids([track(1, x, 3.5, vx=vx)]) == []


@pytest.mark.req("CA-DEC-001")
def test_cars_in_the_ego_lane_are_threats_only_when_the_ego_closes_on_them():
    slower = track(1, 80.0, 0.2, vx=16.7)
    same_speed = track(2, 40.0, 0.0, vx=22.2)
    faster = track(3, 30.0, 0.0, vx=30.0)
    braking_same_speed = track(4, 40.0, 0.0, vx=22.2, ax=-7.0)
    stationary_far = track(5, 140.0, 0.0)  # beyond the 5 s horizon, still in the lane
    behind = track(6, -20.0, 0.0, vx=10.0)
    ids = threat_ids([slower, same_speed, faster, braking_same_speed, stationary_far, behind])
    assert sorted(ids) == [1, 4, 5]


@pytest.mark.req("CA-DEC-001")
def test_oncoming_car_across_the_centre_line_is_a_threat_in_its_lane_it_is_not():
    # crossing the centre line (y = 1.75) by 1 m: right edge at 0.75 m, centre at 1.7 m
    across = track(1, 100.0, 0.75 + 0.95, vx=-16.7, heading=math.pi)
    in_lane = track(2, 100.0, 3.5, vx=-16.7, heading=math.pi)
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    selection = selector.select([across, in_lane], ego(16.7))
    assert [th.target.track_id for th in selection.threats] == [1]
    assert {t.track_id for t in selection.targets} == {1, 2}  # the planner sees both
    assert all(t.motion is MotionClass.ONCOMING for t in selection.targets)
    assert selection.threats[0].time_to_conflict == pytest.approx((100.0 - 2.25) / 33.4, abs=0.06)


@pytest.mark.req("CA-DEC-001")
def test_threats_are_ordered_most_urgent_first():
    near = track(1, 30.0, 0.0)
    far = track(2, 60.0, 0.0)
    walker = pedestrian(3, gap=20.0, y=-2.0, vy=2.5)
    assert threat_ids([far, near, walker])[:2] == [3, 1]


@pytest.mark.req("CA-DEC-002")
def test_motion_classes():
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    cases = {
        MotionClass.STATIONARY: track(1, 50.0, 0.0, vx=0.2),
        MotionClass.SAME_DIRECTION: track(2, 50.0, 0.0, vx=16.7, ax=-0.5),
        MotionClass.EMERGENCY_BRAKING: track(3, 50.0, 0.0, vx=16.7, ax=-7.0),
        MotionClass.ONCOMING: track(4, 50.0, 1.7, vx=-16.7, heading=math.pi),
        MotionClass.CROSSING: pedestrian(5, 30.0, -2.0),
    }
    for expected, tr in cases.items():
        selector.classify(tr, 0.0)
        assert selector.classify(tr, 1.0) is expected, expected


@pytest.mark.req("CA-DEC-002")
def test_emergency_braking_class_has_hysteresis():
    cfg = DecisionConfig()
    selector = TargetSelector(cfg, VEHICLE)
    middle = 0.5 * (cfg.emergency_decel + cfg.emergency_decel_exit)
    wait = cfg.emergency_confirm_time
    sequence = [
        (0.0, -0.5), (0.1, -middle), (0.2, -3.0), (0.2 + 0.5 * wait, -3.0), (0.2 + wait, -3.0),
        (0.5, -middle), (0.6, -0.5 * cfg.emergency_decel_exit), (0.7, -3.0),
    ]  # fmt: skip
    got = [selector.classify(track(1, 50.0, 0.0, vx=16.7, ax=a), t) for t, a in sequence]
    b, s = MotionClass.EMERGENCY_BRAKING, MotionClass.SAME_DIRECTION
    assert got == [s, s, s, s, b, b, s, s]


@pytest.mark.req("CA-DEC-002")
def test_an_uncertain_acceleration_estimate_is_not_emergency_braking():
    """At track birth the acceleration is barely known: a large estimate must not class it."""
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    young = dataclasses.replace(track(1, 50.0, 0.0, vx=16.7, ax=-5.0), cov=np.eye(6) * 4.0)
    assert all(selector.classify(young, t) is MotionClass.SAME_DIRECTION for t in (0.0, 0.5, 1.0))


@pytest.mark.req("CA-DEC-001")
def test_gap_is_bumper_to_near_face_along_the_road():
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    sel = selector.select([track(1, 46.0, 0.0, vx=16.7), pedestrian(2, 30.0, -2.0)], ego(25.0))
    gaps = {t.track_id: t.gap for t in sel.targets}
    assert gaps[1] == pytest.approx(46.0 - 2.25)
    assert gaps[2] == pytest.approx(30.0)
    turned = selector.select([track(3, 46.0, 0.0, heading=math.pi / 2)], ego(25.0)).targets[0]
    assert turned.gap == pytest.approx(46.0 - 0.95)  # a car across the road shows its side
