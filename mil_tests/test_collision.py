"""Footprint geometry and the collision monitor against hand-computed contacts."""

from __future__ import annotations

import math

import pytest

from mil.collision import CollisionMonitor, EgoSample, corners, distance, intersect
from models.actors import ActorSpec, ActorState


@pytest.mark.req("MIL-003")
def test_rectangles_touch_overlap_and_separate() -> None:
    a = corners(0.0, 0.0, 0.0, 4.0, 2.0)
    assert intersect(a, corners(3.9, 0.0, 0.0, 4.0, 2.0))
    assert not intersect(a, corners(4.1, 0.0, 0.0, 4.0, 2.0))
    assert distance(a, corners(5.0, 0.0, 0.0, 4.0, 2.0)) == pytest.approx(1.0)
    assert distance(a, corners(5.0, 4.0, 0.0, 4.0, 2.0)) == pytest.approx(math.hypot(1.0, 2.0))


@pytest.mark.req("MIL-003")
def test_rotated_rectangle_corner_is_what_hits() -> None:
    # a 2 x 2 square turned 45 deg: its corner reaches sqrt(2) from its centre
    a = corners(0.0, 0.0, 0.0, 2.0, 2.0)
    r = math.sqrt(2.0)
    assert intersect(a, corners(1.0 + r - 0.01, 0.0, math.pi / 4, 2.0, 2.0))
    assert not intersect(a, corners(1.0 + r + 0.01, 0.0, math.pi / 4, 2.0, 2.0))
    # aligned bounding boxes would overlap here; the oriented shapes do not
    assert not intersect(
        corners(0.0, 0.0, math.pi / 4, 4.0, 0.5), corners(1.5, -1.2, 0.0, 1.0, 1.0)
    )


def _ego(t: float, x: float, v: float, y: float = 0.0) -> EgoSample:
    return EgoSample(t=t, x=x, y=y, yaw=0.0, vx=v, vy=0.0)


def _drive(monitor: CollisionMonitor, ego_v: float, obj: ActorState, y: float = 0.0, h=0.01):
    from models.actors import propagate

    for k in range(1000):
        t0 = k * h
        e0, e1 = _ego(t0, ego_v * t0, ego_v, y), _ego(t0 + h, ego_v * (t0 + h), ego_v, y)
        if monitor.check(e0, e1, [obj]) is not None:
            return monitor.contact
        obj = propagate(obj, h)
    return None


@pytest.mark.req("MIL-003")
def test_contact_time_to_a_millisecond_and_impact_speed() -> None:
    spec = ActorSpec("lead", "car", 4.0, 2.0, 30.0, 0.0)
    mon = CollisionMonitor(4.0, 2.0, [spec])
    lead = ActorState(0.0, 30.0, 0.0, 0.0, 10.0, 0.0)
    contact = _drive(mon, 25.0, lead)
    t_exact = (30.0 - 4.0) / (25.0 - 10.0)  # centres 4 m apart at contact
    assert contact is not None and contact.actor == "lead"
    assert t_exact <= contact.t + 1e-9 < t_exact + 1e-3 + 1e-9
    assert contact.impact_speed == pytest.approx(15.0)


@pytest.mark.req("MIL-003")
def test_braking_target_impact_speed_is_the_relative_speed_then() -> None:
    spec = ActorSpec("lead", "car", 4.0, 2.0, 20.0, 0.0)
    mon = CollisionMonitor(4.0, 2.0, [spec])
    lead = ActorState(0.0, 20.0, 0.0, 0.0, 10.0, 0.0, accel=-2.0, target_speed=0.0)
    contact = _drive(mon, 12.0, lead)
    # still braking (it stops at 5 s): gap 16 = 12 t - (10 t - t^2) -> t^2 + 2 t - 16 = 0
    t_exact = -1.0 + math.sqrt(17.0)
    assert t_exact <= contact.t + 1e-9 < t_exact + 1e-3
    # the relative speed grows 2 m/s per s, so 1 ms of resolution is 2 mm/s
    assert contact.impact_speed == pytest.approx(12.0 - (10.0 - 2.0 * t_exact), abs=2.1e-3)


@pytest.mark.req("MIL-003")
def test_passing_with_a_small_side_clearance_is_no_contact() -> None:
    spec = ActorSpec("parked", "car", 4.0, 2.0, 30.0, 2.1)  # 0.1 m beside the ego's side
    mon = CollisionMonitor(4.0, 2.0, [spec])
    assert _drive(mon, 25.0, ActorState(0.0, 30.0, 2.1, 0.0, 0.0, 0.0)) is None
    assert mon.min_distance == pytest.approx(0.1, abs=1e-9)


def _boundary(box: list[tuple[float, float]], n: int = 400) -> list[tuple[float, float]]:
    pts = []
    for i in range(4):
        (x0, y0), (x1, y1) = box[i], box[(i + 1) % 4]
        pts += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n)]
    return pts


@pytest.mark.req("MIL-003")
def test_distance_matches_brute_force_on_random_rectangles() -> None:
    import numpy as np

    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(60):
        a = corners(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0.3, 5), rng.uniform(0.3, 2.5))
        b = corners(
            *rng.uniform(-6, 6, 2), rng.uniform(-3, 3), rng.uniform(0.3, 5), rng.uniform(0.3, 2.5)
        )
        pa, pb = np.array(_boundary(a, 100)), np.array(_boundary(b, 100))
        brute = float(np.min(np.hypot(*(pa[:, None, :] - pb[None, :, :]).transpose(2, 0, 1))))
        d = distance(a, b)
        if d == 0.0:
            assert intersect(a, b)
            continue
        # boundary sampled every <= 5 cm: brute force is at most a few cm above the truth
        assert d <= brute + 1e-12 and brute - d < 0.03
        checked += 1
    assert checked > 20
