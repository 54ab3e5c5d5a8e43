"""The actor model's shaped transitions against their closed forms, worked out by hand."""

from __future__ import annotations

import math

import pytest

from models.actors import Actor, ActorEvent, ActorSpec, EgoView, Sync, Trigger


def _actor(events: tuple[ActorEvent, ...], **kw: float) -> Actor:
    base = {"name": "a", "type": "car", "length": 4.0, "width": 2.0, "x": 0.0, "y": 0.0}
    return Actor(ActorSpec(**(base | kw), events=events))


def _run(actor: Actor, t_end: float, h: float = 0.01, ego=None) -> list[tuple[float, float, float]]:
    out, k = [], 0
    while k * h < t_end - 1e-12:
        t = k * h
        view = ego(t) if ego else None
        actor.update(t, actor.near_face_x() - (view.x_front if view else -1e9), view)
        actor.advance(h)
        k += 1
        out.append((actor.state.t, actor.state.x, actor.state.y))
    return out


@pytest.mark.req("OSC-010")
@pytest.mark.parametrize(
    ("shape", "integral"),
    [
        ("linear", lambda s: s * s / 2),
        ("cubic", lambda s: s**3 - s**4 / 2),  # of 3 s^2 - 2 s^3
        ("sinusoidal", lambda s: s / 2 - math.sin(math.pi * s) / (2 * math.pi)),
    ],
)
def test_speed_profiles_follow_their_shape(shape: str, integral) -> None:
    v0, v1, T = 10.0, 4.0, 2.0
    a = _actor((ActorEvent(Trigger(time=0.0), speed=v1, shape=shape, duration=T),), speed=v0)
    for t, x, _ in _run(a, 3.0):
        s = min(t / T, 1.0)
        expected = v0 * min(t, T) + (v1 - v0) * T * integral(s) + v1 * max(0.0, t - T)
        assert x == pytest.approx(expected, abs=1e-9)
    assert a.state.speed == v1 and a.state.speed_profile is None


@pytest.mark.req("OSC-010")
def test_speed_profile_by_distance_and_by_rate() -> None:
    # by distance: a symmetric shape covers d at the mean speed, so T = 2 d / (v0 + v1)
    a = _actor(
        (ActorEvent(Trigger(time=0.0), speed=6.0, shape="cubic", distance=16.0),), speed=10.0
    )
    _run(a, 2.0)
    assert a.state.x == pytest.approx(16.0, abs=1e-9) and a.state.speed == 6.0
    # by rate: the average rate, T = |dv| / rate = 2 s
    a = _actor(
        (ActorEvent(Trigger(time=0.0), speed=6.0, shape="sinusoidal", rate=2.0),), speed=10.0
    )
    _run(a, 3.0)
    assert a.state.x == pytest.approx(16.0 + 6.0, abs=1e-9)


@pytest.mark.req("OSC-010")
def test_lateral_profiles_by_time_distance_and_peak_acceleration() -> None:
    ev = ActorEvent(Trigger(time=1.0), y=3.5, lateral_shape="sinusoidal", lateral_duration=4.0)
    a = _actor((ev,), speed=10.0)
    for t, x, y in _run(a, 6.0):
        tau = min(max(t - 1.0, 0.0) / 4.0, 1.0)
        assert y == pytest.approx(3.5 * (1 - math.cos(math.pi * tau)) / 2, abs=1e-9)
        assert x == pytest.approx(10.0 * t, abs=1e-9)
    assert a.state.lateral_speed == 0.0
    # by travelled distance: halfway along 40 m at 10 m/s (2 s) a cubic is at half the offset
    ev = ActorEvent(Trigger(time=0.0), y=-3.0, lateral_shape="cubic", lateral_distance=40.0)
    a = _actor((ev,), speed=10.0)
    _run(a, 2.0)
    assert a.state.y == pytest.approx(-1.5, abs=1e-9)
    # within a peak lateral acceleration: cubic T = sqrt(6 d / a) = sqrt(6 * 2 / 3) = 2 s
    ev = ActorEvent(Trigger(time=0.0), y=2.0, lateral_shape="cubic", lateral_accel=3.0)
    a = _actor((ev,), speed=0.0)
    _run(a, 1.0)
    assert a.state.y == pytest.approx(1.0, abs=1e-9)
    _run(a, 1.0)
    assert a.state.y == 2.0


@pytest.mark.req("OSC-010")
def test_ego_triggers_delay_and_rising_edge() -> None:
    def ego(t: float) -> EgoView:
        return EgoView(20.0 * t, 0.0, 0.0, 20.0)

    # headway: gap / 20 <= 1 s; the actor's near face at 50 - 2 = 48 m: t >= 1.4 s, + 0.5 s delay
    ev = ActorEvent(Trigger(headway=1.0, delay=0.5), speed=0.0)
    a = _actor((ev,), x=50.0)
    _run(a, 3.0, ego=ego)
    assert a.fired[0][0] == pytest.approx(1.9, abs=1e-9)
    # rising: a condition true at the start fires only after it has been false
    ev = ActorEvent(Trigger(distance=100.0, point=(0.0, 0.0), rising=True), speed=1.0)
    a = _actor((ev,), x=50.0)
    _run(a, 8.0, ego=ego)
    assert a.fired == []
    # ttc: 48 / (20 - 10) <= 2 s once the gap is 20 m: 48 - 10 t = 20 -> t = 2.8 s
    ev = ActorEvent(Trigger(ttc=2.0), speed=0.0)
    a = _actor((ev,), x=50.0, speed=10.0)
    _run(a, 4.0, ego=ego)
    assert a.fired[0][0] == pytest.approx(2.8, abs=0.01 + 1e-9)


@pytest.mark.req("OSC-010")
def test_synchronisation_without_final_speed_arrives_with_the_master() -> None:
    def ego(t: float) -> EgoView:
        return EgoView(20.0 * t, 0.0, 0.0, 20.0)

    # the ego reaches x = 100 at t = 5 s; the actor, 10 m from its point, moves at 2 m/s
    sync = Sync(ego_x=100.0, point=(0.0, 10.0))
    ev = ActorEvent(Trigger(time=0.0), sync=sync)
    a = _actor((ev,), x=0.0, heading=math.pi / 2)
    for t, _, y in _run(a, 5.0, ego=ego):
        assert y == pytest.approx(2.0 * t, abs=1e-9)


@pytest.mark.req("OSC-013")
def test_condition_groups_or_and_conditions_and() -> None:
    def ego(t: float) -> EgoView:
        return EgoView(20.0 * t, 0.0, 0.0, 20.0)

    # (gap <= 30 and t >= 2.5) or t >= 4: the gap 48 - 20 t is 30 at 0.9 s, so 2.5 s
    both = Trigger(any_of=((Trigger(gap=30.0), Trigger(time=2.5)), (Trigger(time=4.0),)))
    a = _actor((ActorEvent(both, speed=5.0),), x=50.0)
    _run(a, 5.0, ego=ego)
    assert a.fired[0][0] == pytest.approx(2.5, abs=1e-9)
    # the second group alone: the gap never falls to 1 m before t = 4 s (it does at 2.35 s)
    late = Trigger(any_of=((Trigger(gap=1.0), Trigger(time=3.0)), (Trigger(time=4.0),)))
    a = _actor((ActorEvent(late, speed=5.0),), x=50.0, speed=20.0)
    _run(a, 5.0, ego=ego)
    assert a.fired[0][0] == pytest.approx(4.0, abs=1e-9)


@pytest.mark.req("OSC-014")
def test_speed_conditions_on_the_ego_and_the_actor() -> None:
    def braking(t: float) -> EgoView:  # the ego from 20 m/s at 4 m/s^2
        return EgoView(20.0 * t - 2.0 * t * t, 0.0, 0.0, max(0.0, 20.0 - 4.0 * t))

    # the ego's speed at most 12 m/s: t = 2 s
    a = _actor((ActorEvent(Trigger(ego_speed=12.0), speed=0.0),), x=500.0)
    _run(a, 3.0, ego=braking)
    assert a.fired[0][0] == pytest.approx(2.0, abs=1e-9)
    # the ego at least 5 m/s faster than the actor at 10 m/s, while it brakes: not after 1.25 s
    rel = Trigger(relative_speed=5.0, above=True)
    a = _actor((ActorEvent(rel, speed=0.0),), x=500.0, speed=10.0)
    _run(a, 3.0, ego=braking)
    assert a.fired[0][0] == 0.0  # 20 - 10 >= 5 at once
    late = Trigger(relative_speed=5.0)  # at most 5 m/s faster: 20 - 4 t - 10 <= 5 -> 1.25 s
    a = _actor((ActorEvent(late, lateral_speed=1.0),), x=500.0, speed=10.0)
    _run(a, 3.0, ego=braking)
    assert a.fired[0][0] == pytest.approx(1.25, abs=1e-9)
    # the actor's own speed: braking at 2 m/s^2 from 10 m/s, at most 4 m/s after 3 s
    own = ActorEvent(Trigger(own_speed=4.0), lateral_speed=1.0)
    a = _actor((ActorEvent(Trigger(time=0.0), accel=-2.0), own), speed=10.0)
    _run(a, 4.0)
    assert 3.0 - 1e-9 <= a.fired[1][0] <= 3.01 + 1e-9  # at most one step after the crossing


@pytest.mark.req("OSC-015")
def test_following_a_polyline_at_speed_and_by_vertex_times() -> None:
    from models.actors import Polyline

    # at 5 m/s from (0, 0) along 10 m to +x, then 10 m to +y: at 3 s it is 5 m up the second leg
    path = Polyline(((0.0, 0.0), (10.0, 0.0), (10.0, 10.0)))
    a = _actor((ActorEvent(Trigger(time=0.0), path=path),), speed=5.0)
    _run(a, 3.0)
    assert (a.state.x, a.state.y) == pytest.approx((10.0, 5.0), abs=1e-9)
    assert a.state.heading == pytest.approx(math.pi / 2, abs=1e-12)
    _run(a, 2.0)  # past the end: on, straight, at its speed
    assert (a.state.x, a.state.y) == pytest.approx((10.0, 15.0), abs=1e-9)
    # timed: (0, 0) at 0 s, (6, 8) at 2 s (5 m/s), (6, 0) at 6 s (2 m/s)
    timed = Polyline(((0.0, 0.0), (6.0, 8.0), (6.0, 0.0)), (0.0, 2.0, 6.0))
    a = _actor((ActorEvent(Trigger(time=1.0), path=timed),), x=3.0, speed=1.0)
    for t, x, y in _run(a, 6.0):
        if t >= 1.0 + 1e-9:
            tau = t - 1.0
            if tau <= 2.0:
                expected = (3.0 * tau, 4.0 * tau)
            else:
                expected = (6.0, 8.0 - 2.0 * (tau - 2.0))
            assert (x, y) == pytest.approx(expected, abs=1e-9)
    assert a.state.speed == pytest.approx(2.0)


@pytest.mark.req("OSC-016")
def test_an_event_after_another_starts_or_ends() -> None:
    # event 0: a 2 s lane change from t = 1; event 1 when it ends (3 s, seen at most two points
    # later: the profile ends within the step after 3 s, the end is seen at the point after it);
    # event 2 when it starts
    change = ActorEvent(Trigger(time=1.0), y=3.5, lateral_shape="cubic", lateral_duration=2.0)
    after_end = ActorEvent(Trigger(after=0), speed=0.0)
    at_start = ActorEvent(Trigger(after=0, started=True), heading=0.0)
    a = _actor((change, after_end, at_start), speed=10.0)
    _run(a, 4.0)
    fired = dict((i, t) for t, i in a.fired)
    assert fired[0] == pytest.approx(1.0, abs=1e-9)
    assert fired[2] == pytest.approx(1.0, abs=1e-9)  # the same point: it comes later in order
    assert 3.0 - 1e-9 <= fired[1] <= 3.02 + 1e-9
    assert a.state.y == 3.5 and a.state.speed == 0.0


@pytest.mark.req("OSC-017")
def test_keeping_a_distance_and_relative_speeds() -> None:
    from models.actors import Keep

    def braking(t: float) -> EgoView:  # from 20 m/s at 4 m/s^2, from x_front = 0
        return EgoView(20.0 * t - 2.0 * t * t, 0.0, 0.0, max(0.0, 20.0 - 4.0 * t))

    # 12 m from the ego front to its near face (half length 2 m), at the ego's speed
    a = _actor((ActorEvent(Trigger(time=0.0), keep=Keep(distance=12.0)),), x=80.0)
    for t, x, _ in _run(a, 2.0, ego=braking):
        ego = braking(t - 0.01)  # held at the last point, then advanced one step at its speed
        assert x == pytest.approx(ego.x_front + 12.0 + 2.0 + ego.speed * 0.01, abs=1e-9)
    # a time gap of 1 s at the ego's speed, placed once (not continuous), then on at its speed
    once = Keep(time_gap=1.0, continuous=False)
    a = _actor((ActorEvent(Trigger(time=1.0), keep=once),), x=80.0)
    _run(a, 3.0, ego=braking)
    x1 = braking(1.0).x_front + 16.0 + 2.0
    assert a.state.x == pytest.approx(x1 + 16.0 * 2.0, abs=1e-9) and a.state.speed == 16.0
    # 5 m/s slower than the ego when it fires (at 1 s: 16 - 5), and its own speed times 0.5
    rel = ActorEvent(Trigger(time=1.0), speed=-5.0, relative_to="ego")
    half = ActorEvent(Trigger(time=2.0), speed=0.5, relative_to="self", factor=True)
    a = _actor((rel, half), x=80.0, speed=30.0)
    _run(a, 1.5, ego=braking)
    assert a.state.speed == pytest.approx(11.0, abs=1e-12)
    a = _actor((rel, half), x=80.0, speed=30.0)
    _run(a, 2.5, ego=braking)
    assert a.state.speed == pytest.approx(5.5, abs=1e-12)
