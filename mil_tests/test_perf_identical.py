"""Issue 18, third pass: each cheaper call the loop now makes gives what the general call it
replaces gives, bit for bit (the golden master checks the whole runs; these the paths a run may
not reach, such as a singular matrix)."""

from __future__ import annotations

import copy
import dataclasses
import enum

import numpy as np
import pytest

from controller.path_frame import PathFrame
from controller.tracking import _inverse, _slogdet
from controller.types import Plan
from mil.collision import corners, distance, rect_distance
from models.actors import Actor


def _spd_stacks(seed: int, m: int, count: int) -> list[np.ndarray]:
    """Stacks of two symmetric positive definite m x m matrices, as an innovation covariance
    H P H^T + R is (a Gram matrix plus a positive diagonal)."""
    rng = np.random.default_rng(seed)
    stacks = []
    for _ in range(count):
        a = rng.standard_normal((2, m, 6)) * rng.uniform(0.01, 10.0)
        stacks.append(a @ a.transpose(0, 2, 1) + np.diag(rng.uniform(0.01, 1.0, m)))
    return stacks


@pytest.mark.req("PRP-020")
@pytest.mark.parametrize("m", [4, 2])
def test_tracker_inverse_and_log_determinant_equal_numpys(m: int) -> None:
    for s in _spd_stacks(20 + m, m, 500):
        sign, logdet = _slogdet(s)
        expected = np.linalg.slogdet(s)
        assert np.array_equal(sign, expected.sign) and np.array_equal(logdet, expected.logabsdet)
        assert np.array_equal(_inverse(s, sign), np.linalg.inv(s))


@pytest.mark.req("PRP-020")
def test_tracker_inverse_refuses_a_singular_matrix_as_numpy_does() -> None:
    s = _spd_stacks(7, 4, 1)[0]
    s[1] = np.outer([1.0, 2.0, 0.0, 1.0], [1.0, 2.0, 0.0, 1.0])  # rank one: singular
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(s)
    with pytest.raises(np.linalg.LinAlgError, match="Singular matrix"):
        _inverse(s, _slogdet(s)[0])


def _projection_as_before(frame: PathFrame, x: float, y: float) -> tuple[float, ...]:
    """PathFrame.project as it was written before issue 18's third pass (fresh arrays, np.clip,
    numpy scalars): the general formula the buffered one must reproduce bit for bit."""
    px = x - frame._x[:-1]
    py = y - frame._y[:-1]
    t = np.clip((px * frame._dx + py * frame._dy) / frame._seg_len2, 0.0, 1.0)
    ex = px - t * frame._dx
    ey = py - t * frame._dy
    i = int(np.argmin(ex * ex + ey * ey))
    ti = float(t[i])
    seg_len = float(np.sqrt(frame._seg_len2[i]))
    cross = (frame._dx[i] * py[i] - frame._dy[i] * px[i]) / seg_len
    s = float(frame._s[i] + ti * seg_len)
    heading = float(frame._tangent[i] + ti * (frame._tangent[i + 1] - frame._tangent[i]))
    return s, float(cross), heading, float(frame.curvature(s))


def _plans() -> list[Plan]:
    """Coarse lane changes (resampled by the spline), fine ones (used as they are) and straight
    lines along x exactly (tangent 0.0, points on the line: the signed zeros)."""
    plans = []
    for dt, v, offset in ((0.1, 25.0, 3.5), (0.1, 8.0, -2.0), (0.005, 20.0, 1.5), (0.1, 15.0, 0.0)):
        t = np.arange(0.0, 3.0 + dt / 2, dt)
        y = offset * (1.0 - np.cos(np.pi * np.clip(t / 2.5, 0.0, 1.0))) / 2.0
        zeros = np.zeros_like(t)
        plans.append(Plan(t, v * t, y, zeros, zeros, zeros, zeros, 1, zeros, zeros))
    return plans


@pytest.mark.req("PRP-021")
def test_path_projection_equals_the_general_formula_bit_for_bit() -> None:
    rng = np.random.default_rng(21)
    for plan in _plans():
        frame = PathFrame(plan)
        xs = np.concatenate((rng.uniform(-20.0, 100.0, 400), plan.x, [-0.0, 0.0]))
        ys = np.concatenate((rng.uniform(-5.0, 5.0, 400), plan.y, [-0.0, 0.0]))
        for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
            now = frame.project(x, y)
            got = (now.s, now.lateral_error, now.heading, now.curvature)
            expected = _projection_as_before(frame, x, y)
            assert np.array_equal(np.array(got), np.array(expected)), (x, y, got, expected)
            assert np.array_equal(np.signbit(got), np.signbit(expected)), (x, y, got, expected)


@pytest.mark.req("PRP-022")
def test_rectangle_distance_equals_the_corner_list_distance_bit_for_bit() -> None:
    rng = np.random.default_rng(22)
    overlapping = far = 0
    for _ in range(20000):
        scale = rng.choice([1.0, 1e3, 1e6, 1e20])
        a = (rng.uniform(-5, 5) * scale, rng.uniform(-5, 5), rng.uniform(-4, 4))
        a += (rng.uniform(0.3, 6), rng.uniform(0.3, 3))
        heading = rng.choice([0.0, np.pi / 2, rng.uniform(-4, 4)])
        b = (a[0] + rng.uniform(-12, 12), a[1] + rng.uniform(-6, 6), heading)
        b += (rng.uniform(0.3, 6), rng.uniform(0.3, 3))
        a, b = tuple(map(float, a)), tuple(map(float, b))
        expected = distance(corners(*a), corners(*b))
        assert rect_distance(a, b) == expected and np.signbit(rect_distance(a, b)) == np.signbit(
            expected
        ), (a, b)
        overlapping += expected == 0.0
        far += scale == 1e20
    assert overlapping > 1000 and far > 1000  # both branches and the degenerate frame were met


def _immutable(value: object) -> bool:
    """Whether `value` cannot change: a number, string, None, enum member, class, or a tuple,
    frozenset or frozen dataclass of such values."""
    if value is None or isinstance(value, bool | int | float | str | type | enum.Enum):
        return True
    if isinstance(value, tuple | frozenset):
        return all(_immutable(v) for v in value)
    if dataclasses.is_dataclass(value):
        frozen = type(value).__dataclass_params__.frozen  # type: ignore[attr-defined]
        fields = dataclasses.fields(value)
        return frozen and all(_immutable(getattr(value, f.name)) for f in fields)
    return False


def _check_actor_copy(actor: Actor, twin: Actor) -> None:
    """The fork's actor: attributes equal to the original's and no mutable container shared;
    the original's attributes are immutable or containers (one level) of immutable items."""
    assert type(twin) is Actor and twin is not actor
    assert twin.__dict__.keys() == actor.__dict__.keys()
    for name, value in actor.__dict__.items():
        copied = twin.__dict__[name]
        if name == "_ghosts":
            assert copied.keys() == value.keys()
            for key, ghost in value.items():
                _check_actor_copy(ghost, copied[key])
        elif name == "_claims":
            assert copied == value and copied is not value
            assert all(
                copied[i] is not parts and _immutable(frozenset(parts))
                for i, parts in value.items()
            )
        elif isinstance(value, list | set | dict):
            items = list(value.items()) if isinstance(value, dict) else list(value)
            assert _immutable(tuple(items)), (name, value)
            assert copied == value and copied is not value, name
        else:
            assert _immutable(value), (name, value)
            assert copied is value, name


@pytest.mark.req("PRP-023")
def test_a_forks_actors_sensor_and_monitor_are_independent_equal_copies() -> None:
    from mil.campaign.spec import load_campaign
    from mil.loop import Loop
    from mil.runner import make_controller, start_plant
    from mil.scenario import load_scenario
    from models.plant import PlantInputs

    cases = load_campaign("traffic").cases()
    first_of_family = list({c.sweep: c for c in reversed(cases)}.values())[:6]
    scenarios = [load_scenario("oncoming")] + [
        load_scenario(c.scenario, overrides=c.overrides) for c in first_of_family
    ]
    for scenario in scenarios:
        plant, geometry = start_plant(scenario)
        loop = Loop(scenario, plant, PlantInputs, make_controller("paper"), geometry)
        for until in (1, 120, 240):
            loop.run(until_k=until)
            actors, sensor, _, monitor = loop.fork().world
            for actor, twin in zip(loop.actors, actors, strict=True):
                _check_actor_copy(actor, twin)
            assert monitor is not loop.monitor and monitor.__dict__ == loop.monitor.__dict__
            assert all(_immutable(v) for v in loop.monitor.__dict__.values())
            # the sensor's copy draws what the original draws next, without disturbing it
            reference = copy.deepcopy(loop.sensor._generator()).standard_normal(8)
            assert np.array_equal(sensor._generator().standard_normal(8), reference)
            assert np.array_equal(loop.sensor._generator().standard_normal(8), reference)
        plant.close()
