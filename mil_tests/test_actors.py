"""Other road users: event-driven kinematics against closed-form motion."""

from __future__ import annotations

import math

import pytest

from models.actors import Actor, ActorEvent, ActorSpec, Trigger


def _actor(events: tuple[ActorEvent, ...] = (), **kw: float) -> Actor:
    base = {"name": "a", "type": "car", "length": 4.0, "width": 2.0, "x": 50.0, "y": 0.0}
    return Actor(ActorSpec(**(base | kw), events=events))


def _run(actor: Actor, t_end: float, h: float = 0.01, ego_x=lambda t: -1e9) -> None:
    k = 0
    while k * h < t_end - 1e-12:
        t = k * h
        actor.update(t, actor.near_face_x() - ego_x(t))
        actor.advance(h)
        k += 1


@pytest.mark.req("SCN-005")
def test_braking_to_standstill_covers_v2_over_2a() -> None:
    a = _actor((ActorEvent(Trigger(time=0.0), accel=-7.0),), speed=16.7)
    _run(a, 5.0)
    assert a.state.speed == 0.0
    assert a.state.x - 50.0 == pytest.approx(16.7**2 / (2 * 7.0), abs=1e-9)
    assert a.state.accel == 0.0  # stays at rest


@pytest.mark.req("SCN-005")
def test_accelerating_to_a_speed_then_holding_it() -> None:
    a = _actor((ActorEvent(Trigger(time=1.0), accel=2.0, speed=15.0),), speed=10.0)
    _run(a, 6.0)
    # 1 s at 10, 2.5 s accelerating to 15, 2.5 s at 15
    assert a.state.speed == 15.0
    assert a.state.x - 50.0 == pytest.approx(10.0 + (10.0 * 2.5 + 0.5 * 2.0 * 2.5**2) + 37.5)


@pytest.mark.req("SCN-005")
def test_speed_target_below_uses_the_magnitude_of_accel() -> None:
    a = _actor((ActorEvent(Trigger(time=0.0), accel=3.0, speed=4.0),), speed=10.0)
    _run(a, 3.0)
    assert a.state.speed == 4.0
    assert a.state.x - 50.0 == pytest.approx((10.0**2 - 4.0**2) / 6.0 + 4.0 * 1.0)


@pytest.mark.req("SCN-005")
def test_heading_and_lateral_speed_changes() -> None:
    events = (
        ActorEvent(Trigger(time=1.0), heading=math.pi / 2),
        ActorEvent(Trigger(time=2.0), lateral_speed=-0.5, speed=0.0),
    )
    a = _actor(events, speed=2.0)
    _run(a, 4.0)
    assert a.state.x == pytest.approx(52.0, abs=1e-12)
    assert a.state.y == pytest.approx(2.0 - 0.5 * 2.0, abs=1e-12)
    assert (a.state.vx, a.state.vy) == pytest.approx((0.0, -0.5), abs=1e-12)


@pytest.mark.req("SCN-005")
def test_gap_trigger_fires_at_the_first_step_at_or_below_the_gap() -> None:
    a = _actor((ActorEvent(Trigger(gap=26.0), accel=-7.0),), speed=16.7, x=42.0)
    _run(a, 3.0, ego_x=lambda t: 25.0 * t)
    (t_fired, index) = a.fired[0]
    gap_at = 40.0 - 8.3 * t_fired
    assert index == 0 and gap_at <= 26.0 < gap_at + 8.3 * 0.01 + 1e-9


@pytest.mark.req("SCN-005", "SCN-006")
def test_reveal_latches_once_the_gap_is_reached() -> None:
    a = Actor(ActorSpec("p", "pedestrian", 0.4, 0.6, 30.0, 0.0, visible=Trigger(gap=20.0)))
    a.update(0.0, 25.0)
    assert not a.revealed
    a.update(0.1, 19.9)
    a.update(0.2, 40.0)
    assert a.revealed


@pytest.mark.req("SCN-005")
def test_near_face_of_a_turned_footprint() -> None:
    a = Actor(ActorSpec("p", "pedestrian", 0.4, 0.6, 10.0, 0.0, heading=math.pi / 2))
    assert a.near_face_x() == pytest.approx(10.0 - 0.3, abs=1e-12)
