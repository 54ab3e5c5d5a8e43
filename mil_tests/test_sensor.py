"""The object sensor: field of view, range, occlusion, noise, latency, dropouts, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models.actors import Actor, ActorSpec, Trigger
from models.sensor import EgoPose, Sensor, SensorSpec

AHEAD = EgoPose(0.0, 0.0, 0.0)


def _car(x: float, y: float = 0.0, **kw) -> Actor:
    return Actor(ActorSpec("c", "car", 4.5, 1.9, x, y, **kw))


@pytest.mark.req("SCN-006")
def test_range_and_field_of_view() -> None:
    s = Sensor(SensorSpec(range=100.0, fov=math.radians(60)))
    actors = [_car(50.0), _car(120.0), _car(10.0, 10.0), _car(-20.0)]
    ids = [d.id for d in s.measure(0.0, AHEAD, actors)]
    assert ids == [1]  # 2 out of range, 3 at 45 deg off axis, 4 behind
    wide = Sensor(SensorSpec(range=100.0))
    assert [d.id for d in wide.measure(0.0, AHEAD, actors)] == [1, 3, 4]


@pytest.mark.req("SCN-006")
def test_occluded_actor_is_not_reported_until_revealed() -> None:
    a = _car(40.0, visible=Trigger(gap=30.0))
    s = Sensor(SensorSpec())
    a.update(0.0, 37.75)
    assert s.measure(0.0, AHEAD, [a]) == ()
    a.update(0.01, 29.0)
    assert len(s.measure(0.01, AHEAD, [a])) == 1


@pytest.mark.req("SCN-006")
def test_noise_has_the_given_sigma() -> None:
    s = Sensor(SensorSpec(noise_position=0.3, noise_speed=0.2, seed=7))
    a = _car(40.0, 1.0, speed=10.0)
    xs, ys, vxs = [], [], []
    for k in range(4000):
        (d,) = s.measure(0.01 * k, AHEAD, [a])
        xs.append(d.x)
        ys.append(d.y)
        vxs.append(d.vx)
    # 4000 samples: the sample sigma is within about 3 % of the true one (3 standard errors)
    assert np.mean(xs) == pytest.approx(40.0, abs=0.03)
    assert np.std(xs) == pytest.approx(0.3, rel=0.04)
    assert np.std(ys) == pytest.approx(0.3, rel=0.04)
    assert np.std(vxs) == pytest.approx(0.2, rel=0.04)


@pytest.mark.req("SCN-006")
def test_latency_delivers_old_frames() -> None:
    s = Sensor(SensorSpec(latency=0.05))
    a = _car(40.0)
    got = []
    for k in range(10):
        t = 0.01 * k
        got.append(s.measure(t, AHEAD, [a]))
    assert all(frame == () for frame in got[:5])
    assert [f[0].t_measured for f in got[5:]] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])


@pytest.mark.req("SCN-006")
def test_dropout_rate() -> None:
    s = Sensor(SensorSpec(dropout=0.1, seed=3))
    a = _car(40.0)
    seen = sum(len(s.measure(0.01 * k, AHEAD, [a])) for k in range(5000))
    # binomial(5000, 0.9): sigma = 21 detections
    assert abs(seen - 4500) < 4 * 21


@pytest.mark.req("SCN-006")
def test_same_seed_same_lists_other_seed_other_lists() -> None:
    def frames(seed: int):
        s = Sensor(SensorSpec(noise_position=0.3, dropout=0.2, seed=seed))
        return [s.measure(0.01 * k, AHEAD, [_car(40.0), _car(60.0, 3.0)]) for k in range(50)]

    assert frames(5) == frames(5)
    assert frames(5) != frames(6)


@pytest.mark.req("SCN-006", "MIL-006")
def test_measurement_is_relative_to_the_front_bumper_in_body_axes() -> None:
    yaw = 0.3
    pose = EgoPose(10.0, 2.0, yaw)
    a = _car(30.0, 5.0, speed=8.0, heading=0.1)
    (d,) = Sensor(SensorSpec()).measure(0.0, pose, [a])
    dx, dy = 20.0, 3.0
    assert d.x == pytest.approx(math.cos(yaw) * dx + math.sin(yaw) * dy, abs=1e-12)
    assert d.y == pytest.approx(-math.sin(yaw) * dx + math.cos(yaw) * dy, abs=1e-12)
    assert d.vx == pytest.approx(8.0 * math.cos(0.1 - yaw), abs=1e-12)
    assert d.vy == pytest.approx(8.0 * math.sin(0.1 - yaw), abs=1e-12)
    assert d.heading == pytest.approx(0.1 - yaw, abs=1e-15)
