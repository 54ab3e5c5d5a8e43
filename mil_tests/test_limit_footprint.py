"""The `limit` profile's footprint at the planned heading (issue 15): the clearance a near
obstacle asks of the reference point, the plan check on turned boxes, and a plan past a stopped
car, against hand-computed corners and shapely's polygons."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from controller_fakes import stopped_car
from shapely import affinity
from shapely.geometry import Polygon, box

from controller.hazard import EgoFootprint, strip_clearance
from controller.plan_check import oriented_clearance, plan_clearance
from controller.planner import EvasionPlannerQP
from controller.types import Plan, RoadInfo
from controller.vehicle import VehicleConfig
from mil.benchmarks.planner import ego_state
from mil.controller_files import load_profile

VEHICLE = VehicleConfig()
# A (rear-axle midpoint) to the front and rear bumpers, and the width (the default vehicle's)
EGO = EgoFootprint(front=3.8, rear=1.05, width=1.85)
ROAD = RoadInfo(3.5, 1, 0, 1.0)
# the `limit` profile's planner
LIMIT = load_profile("limit").planner


def _ego_polygon(x: float, y: float, heading: float) -> Polygon:
    """The ego's rectangle with A at (x, y), turned by `heading` about A."""
    body = box(-EGO.rear, -0.5 * EGO.width, EGO.front, 0.5 * EGO.width)
    turned = affinity.rotate(body, heading, origin=(0.0, 0.0), use_radians=True)
    return affinity.translate(turned, x, y)


def _lowest_in_strip(near: float, far: float, heading: float) -> float | None:
    """The lowest y (from A) of the ego over the strip near <= x <= far, by shapely."""
    part = _ego_polygon(0.0, 0.0, heading).intersection(box(near, -10.0, far, 10.0))
    return None if part.is_empty or part.area == 0.0 else part.bounds[1]


@pytest.mark.req("LIM-040")
def test_strip_clearance_at_hand_computed_corners():
    own = EgoFootprint.from_vehicle(VEHICLE)
    assert (own.front, own.rear, own.width) == pytest.approx((EGO.front, EGO.rear, EGO.width))
    th = 0.3  # sin 0.29552, cos 0.95534
    # the facing front corner (S_f, -B/2) turned: x = 3.8 * 0.95534 + 0.925 * 0.29552 = 3.9036,
    # y = 3.8 * 0.29552 - 0.925 * 0.95534 = 0.2393: a strip starting just behind it lets A pass
    # about 0.239 m below the obstacle's edge
    need = strip_clearance(EGO, np.array(3.902), np.array(8.4), np.array(th))
    assert float(need) == pytest.approx(-0.2393, abs=2e-3)
    # just ahead of it nothing reaches the strip
    assert float(strip_clearance(EGO, np.array(3.905), np.array(8.4), np.array(th))) == -np.inf
    # alongside, the facing rear corner (-S_r, -B/2) at x = -0.7398 is the lowest point:
    # y = -(1.05 * 0.29552 + 0.925 * 0.95534) = -1.1940
    need = strip_clearance(EGO, np.array(-5.0), np.array(-0.5), np.array(th))
    assert float(need) == pytest.approx(1.1940, abs=1e-4)
    # unturned, the facing side is B/2 below A wherever it overlaps
    assert float(strip_clearance(EGO, np.array(1.0), np.array(5.5), np.array(0.0))) == 0.925


@pytest.mark.req("LIM-040")
def test_strip_clearance_against_shapely():
    rng = np.random.default_rng(15)
    checked = 0
    for _ in range(400):
        th = float(rng.uniform(0.0, 0.4))
        near = float(rng.uniform(-11.0, 5.0))
        far = near + 4.5
        need = float(strip_clearance(EGO, np.array(near), np.array(far), np.array(th)))
        low = _lowest_in_strip(near, far, th)
        if low is None:
            assert need == -np.inf, (th, near)
            continue
        checked += 1
        assert need >= -low - 1e-9, (th, near)  # never less than the ego needs
        rear_corner_x = -EGO.rear * math.cos(th) + 0.5 * EGO.width * math.sin(th)
        if rear_corner_x <= far:  # the facing edge reaches into the strip: exact
            assert need == pytest.approx(-low, abs=1e-9), (th, near)
    assert checked > 200


def _plan(footprint: bool, speed: float, gap: float) -> tuple[EvasionPlannerQP, bool]:
    # the footprint's own effect: without the onset delay (`steer_delay`, LIM-063)
    config = dataclasses.replace(LIMIT, footprint_heading=footprint, steer_delay=0.0)
    planner = EvasionPlannerQP(config, VEHICLE)
    result = planner.plan(ego_state(speed, VEHICLE), (stopped_car(gap),), ROAD)
    return planner, result.feasible


@pytest.mark.req("LIM-041")
def test_footprint_plan_passes_closer_and_keeps_the_margin():
    speed, gap = 15.0, 17.0
    swept, feasible = _plan(False, speed, gap)
    assert not feasible  # the footprint swept over all headings asks too much this close
    planner, feasible = _plan(True, speed, gap)
    assert feasible
    best = min(
        (c for c in planner.candidates if c.solution is not None),
        key=lambda c: c.solution.objective,
    )
    start = planner._start_from(ego_state(speed, VEHICLE))
    states, dt = best.solution.states, planner.config.dt
    car = box(gap, -0.95, gap + 4.5, 0.95)
    worst = math.inf
    for tau in np.arange(0.0, 3.0, 0.002):  # the QP's path: exact cubic pieces of constant jerk
        k = int(tau // dt)
        s = tau - k * dt
        y, vy, ay, j = states[k]
        y_a = y + vy * s + ay * s * s / 2 + j * s**3 / 6
        vy_a = vy + ay * s + j * s * s / 2
        ego = _ego_polygon(start.x + speed * tau, y_a, math.atan2(vy_a, speed))
        worst = min(worst, ego.distance(car))
    # the bounds hold at samples for each sample's interval; between them the lateral speed
    # may dip below its floor by a little
    assert worst >= LIMIT.extra_margin - 0.03


def _plan_at(x: float, y: float, heading: float) -> Plan:
    t = np.array([0.0, 0.1])
    one = np.full(2, 1.0)
    return Plan(
        t=t,
        x=x * one,
        y=y * one,
        vy=0.0 * one,
        ay=0.0 * one,
        heading=heading * one,
        curvature=0.0 * one,
        side=1,
        corridor_min=-10.0 * one,
        corridor_max=10.0 * one,
    )


@pytest.mark.req("LIM-042")
def test_oriented_clearance_against_shapely():
    rng = np.random.default_rng(42)
    ahead = VEHICLE.cg_to_front - 0.5 * VEHICLE.length
    apart = 0
    for _ in range(300):
        x, y = float(rng.uniform(-7.0, 7.0)), float(rng.uniform(-3.0, 3.0))
        heading = float(rng.uniform(-0.5, 0.5))
        target = dataclasses.replace(stopped_car(5.0), heading=float(rng.uniform(-0.3, 0.3)))
        plan = _plan_at(x, y, heading)
        got = oriented_clearance(plan, (target,), 0.0, VEHICLE)
        ego = affinity.rotate(
            box(
                -0.5 * VEHICLE.length,
                -0.5 * VEHICLE.width,
                0.5 * VEHICLE.length,
                0.5 * VEHICLE.width,
            ),
            heading,
            origin=(0.0, 0.0),
            use_radians=True,
        )
        ego = affinity.translate(ego, x + ahead * math.cos(heading), y + ahead * math.sin(heading))
        car = affinity.rotate(
            box(-2.25, -0.95, 2.25, 0.95), target.heading, origin=(0.0, 0.0), use_radians=True
        )
        car = affinity.translate(car, target.x, target.y)
        distance = ego.distance(car)
        assert (got > 1e-9) == (distance > 1e-9), (x, y, heading)
        if distance > 1e-9:
            apart += 1
            assert got <= distance + 1e-9  # a separating axis never shows more than the gap
            # and the turned boxes never show less than the road-aligned bounds
            assert got >= plan_clearance(plan, (target,), 0.0, VEHICLE) - 1e-9
    assert apart > 100


@pytest.mark.req("LIM-040", "LIM-042")
def test_only_the_limit_profile_turns_the_footprint():
    limit = load_profile("limit")
    assert limit.planner.footprint_heading and limit.decision.plan_check_oriented
    for name in ("paper", "r152"):
        off = load_profile(name)
        assert not off.planner.footprint_heading and not off.decision.plan_check_oriented
