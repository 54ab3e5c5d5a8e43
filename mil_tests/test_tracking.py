"""Object tracking: accuracy, dropouts, braking detection, identities, birth and deletion."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from controller.decision import DecisionConfig
from controller.targets import TargetSelector
from controller.tracking import Tracker, TrackingConfig
from controller.types import EgoState, MotionClass, ObjectClass, SensedObject
from controller.vehicle import VehicleConfig

VEHICLE = VehicleConfig()
DT = 0.01

# truth(t) -> (x, y, vx, vy, ax) of an object's footprint centre in the road frame
Truth = Callable[[float], tuple[float, float, float, float, float]]


def ego_at(t: float, speed: float = 15.0, yaw: float = 0.0) -> EgoState:
    """Ego driving straight along its heading ``yaw`` from the origin (CG) at constant speed."""
    return EgoState(
        t=t, x=speed * t * math.cos(yaw), y=speed * t * math.sin(yaw), yaw=yaw, vx=speed, vy=0.0,
        yaw_rate=0.0, ax=0.0, ay=0.0, road_wheel_angle=0.0, steering_wheel_angle=0.0,
    )  # fmt: skip


def sense(
    sensor_id: int, truth: tuple, ego: EgoState, t_meas: float, rng, sp: float, sv: float
) -> SensedObject:
    """What the sensor reports: relative to the ego's front bumper, in its body axes, noisy."""
    x, y, vx, vy, _ = truth
    bx = ego.x + VEHICLE.cg_to_front * math.cos(ego.yaw)
    by = ego.y + VEHICLE.cg_to_front * math.sin(ego.yaw)
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    dx, dy = x - bx, y - by
    return SensedObject(
        id=sensor_id, t_measured=t_meas,
        x=c * dx + s * dy + rng.normal(0, sp), y=-s * dx + c * dy + rng.normal(0, sp),
        vx=c * vx + s * vy + rng.normal(0, sv), vy=-s * vx + c * vy + rng.normal(0, sv),
        length=4.5, width=1.9, heading=-ego.yaw, cls=ObjectClass.CAR,
    )  # fmt: skip


def run(
    truths: list[Truth],
    duration: float,
    seed: int = 0,
    sp: float = 0.2,
    sv: float = 0.2,
    dropout: float = 0.0,
    latency: float = 0.0,
    ids: Callable[[int, int], int] = lambda k, i: i + 1,
    yaw: float = 0.0,
):
    """Steps a tracker at 100 Hz; yields (t, estimates) per cycle."""
    rng = np.random.default_rng(seed)
    tracker = Tracker(TrackingConfig(), VEHICLE)
    lag = int(round(latency / DT))
    for k in range(int(round(duration / DT)) + 1):
        t = k * DT
        ego = ego_at(t, yaw=yaw)
        objects = []
        if k >= lag:
            t_meas = (k - lag) * DT
            ego_then = ego_at(t_meas, yaw=yaw)
            for i, truth in enumerate(truths):
                if rng.random() >= dropout:
                    objects.append(sense(ids(k, i), truth(t_meas), ego_then, t_meas, rng, sp, sv))
        yield t, tracker.step(ego, tuple(objects))


def accelerating(t: float) -> tuple[float, float, float, float, float]:
    return 40.0 + 10.0 * t + 0.5 * 2.0 * t * t, 0.5, 10.0 + 2.0 * t, 0.0, 2.0


def braking_lead(t_brake: float, decel: float = 7.0, v0: float = 16.7) -> Truth:
    """A lead 30 m ahead at ``v0`` that brakes at ``decel`` from ``t_brake`` to standstill."""
    t_stop = v0 / decel

    def truth(t: float):
        tb = min(max(t - t_brake, 0.0), t_stop)
        x = 30.0 + v0 * min(t, t_brake) + v0 * tb - 0.5 * decel * tb * tb
        braking = 0.0 < t - t_brake < t_stop
        return x, 0.0, v0 - decel * tb, 0.0, -decel if braking else 0.0

    return truth


@pytest.mark.req("CA-TRK-001")
@pytest.mark.parametrize("seed", range(5))
def test_constant_acceleration_target_speed_and_acceleration_errors(seed):
    """0.2 m position noise (and 0.2 m/s speed noise): after 1 s, |dv| < 0.3, |da| < 1."""
    worst_v = worst_a = 0.0
    first_seen = None
    for t, est in run([accelerating], 6.0, seed=seed):
        if est and first_seen is None:
            first_seen = t
        if first_seen is not None and t >= first_seen + 1.0:
            (track,) = est
            _, _, vx, vy, ax = accelerating(t)
            worst_v = max(worst_v, math.hypot(track.vx - vx, track.vy - vy))
            worst_a = max(worst_a, abs(track.ax - ax), abs(track.ay))
    assert first_seen is not None and first_seen <= 0.05
    assert worst_v < 0.3, worst_v
    assert worst_a < 1.0, worst_a


@pytest.mark.req("CA-TRK-002")
@pytest.mark.parametrize("seed", range(3))
def test_twenty_percent_dropouts_lose_no_track(seed):
    truths = [accelerating, lambda t: (60.0 - 5.0 * t, 3.5, -5.0, 0.0, 0.0)]
    seen: list[set[int]] = []
    for t, est in run(truths, 10.0, seed=seed, dropout=0.2):
        if t >= 0.2:
            seen.append({tr.track_id for tr in est})
    assert all(len(ids) == 2 for ids in seen)
    assert all(ids == seen[0] for ids in seen)  # the same two tracks throughout


@pytest.mark.req("CA-TRK-003")
@pytest.mark.parametrize("latency", [0.0, 0.05])
@pytest.mark.parametrize("seed", range(5))
def test_lead_braking_at_7_is_emergency_braking_within_half_a_second(seed, latency):
    selector = TargetSelector(DecisionConfig(), VEHICLE)
    t_brake = 2.0
    classes = {}
    for t, est in run([braking_lead(t_brake)], 3.0, seed=seed, latency=latency):
        if est:
            classes[round(t, 2)] = selector.classify(est[0], t)
    before = [m for t, m in classes.items() if t < t_brake]  # from the track's birth on
    assert before and all(m is MotionClass.SAME_DIRECTION for m in before)
    onset = min(t for t, m in classes.items() if m is MotionClass.EMERGENCY_BRAKING)
    assert t_brake < onset <= t_brake + 0.5, onset
    assert all(
        m is MotionClass.EMERGENCY_BRAKING
        for t, m in classes.items()
        if onset <= t <= t_brake + 2.0
    )


def crossing_pair(t: float, sign: float):
    """Two cars on crossing diagonals, meeting at t = 2 s at (40, 0)."""
    return 40.0 + 8.0 * (t - 2.0), sign * 1.5 * (t - 2.0), 8.0, sign * 1.5, 0.0


@pytest.mark.req("CA-TRK-004")
@pytest.mark.parametrize(
    "ids",
    [lambda k, i: i + 1, lambda k, i: 1000 * k + (i + k) % 2],
    ids=["stable-sensor-ids", "fresh-sensor-ids-each-cycle"],
)
@pytest.mark.parametrize("seed", range(3))
def test_targets_crossing_paths_keep_identities(ids, seed):
    truths = [lambda t: crossing_pair(t, +1.0), lambda t: crossing_pair(t, -1.0)]
    start: dict[int, float] = {}
    end: dict[int, float] = {}
    for t, est in run(truths, 4.0, seed=seed, ids=ids):
        for tr in est:
            if t < 0.5:
                start.setdefault(tr.track_id, tr.y)
            if t >= 3.9:
                end[tr.track_id] = tr.y
    assert len(start) == 2 and set(end) == set(start)
    for track_id, y0 in start.items():
        # the track that began on the y < 0 diagonal ends on the y > 0 side of it, and vice versa
        assert math.copysign(1.0, y0) == -math.copysign(1.0, end[track_id])
        assert abs(end[track_id]) > 2.0


@pytest.mark.req("CA-TRK-005")
def test_birth_confirmation_coasting_and_deletion():
    cfg = TrackingConfig()
    tracker = Tracker(cfg, VEHICLE)
    rng = np.random.default_rng(0)
    truth = lambda t: (30.0 + 10.0 * t, 0.0, 10.0, 0.0, 0.0)  # noqa: E731
    reported = []
    for k in range(100):
        t = k * DT
        ego = ego_at(t)
        objects = (sense(7, truth(t), ego, t, rng, 0.05, 0.05),) if t < 0.5 else ()
        reported.append((t, tracker.step(ego, objects)))
    first = next(t for t, est in reported if est)
    assert first == pytest.approx((cfg.confirm_hits - 1) * DT)
    last = max(t for t, est in reported if est)
    assert last == pytest.approx(0.49 + cfg.max_coast_time, abs=DT + 1e-9)
    for t, est in reported:
        if 0.5 <= t <= last:  # coasting predicts: the unseen object keeps moving at its speed
            assert abs(est[0].x - truth(t)[0]) < 0.2
            assert est[0].coast_time == pytest.approx(t - 0.49)
    assert all(est[0].sensor_id == 7 and len(est) == 1 for _, est in reported if est)


@pytest.mark.req("CA-TRK-006")
@pytest.mark.parametrize("yaw", [0.0, 0.1])
def test_latency_and_ego_motion_are_compensated(yaw):
    """100 ms latency with the ego at 15 m/s: the ego moves 1.5 m between measurement and use."""
    still = lambda t: (50.0, 1.0, 0.0, 0.0, 0.0)  # noqa: E731
    moving = lambda t: (40.0 + 20.0 * t, -1.0, 20.0, 0.0, 0.0)  # noqa: E731
    for t, est in run([still, moving], 2.0, sp=0.0, sv=0.0, latency=0.1, yaw=yaw):
        if t >= 0.5:
            by_truth = sorted(est, key=lambda tr: tr.vx)
            for tr, truth in zip(by_truth, (still(t), moving(t)), strict=True):
                assert abs(tr.x - truth[0]) < 0.05 and abs(tr.y - truth[1]) < 0.05
                assert abs(tr.vx - truth[2]) < 0.05
                assert abs(math.remainder(tr.heading, 2 * math.pi)) < 1e-9


@pytest.mark.req("CA-TRK-007")
def test_bad_object_lists_raise_clear_errors():
    tracker = Tracker(TrackingConfig(), VEHICLE)
    rng = np.random.default_rng(0)
    ego = ego_at(1.0)
    good = sense(1, (30.0, 0.0, 0.0, 0.0, 0.0), ego, 1.0, rng, 0.0, 0.0)
    with pytest.raises(ValueError, match="after the cycle"):
        tracker.step(ego, (sense(1, (30.0, 0.0, 0.0, 0.0, 0.0), ego, 1.5, rng, 0.0, 0.0),))
    with pytest.raises(ValueError, match="duplicate object ids"):
        tracker.step(ego, (good, good))
    with pytest.raises(ValueError, match="non-finite"):
        tracker.step(ego, (SensedObject(**{**good.__dict__, "x": float("nan")}),))
    tracker.step(ego, (good,))
    with pytest.raises(ValueError, match="backwards"):
        tracker.step(ego_at(0.5), ())
    with pytest.raises(ValueError, match="TrackingConfig.sigma_position"):
        TrackingConfig(sigma_position=0.0)
    with pytest.raises(ValueError, match="TrackingConfig.confirm_hits"):
        TrackingConfig(confirm_hits=0)
