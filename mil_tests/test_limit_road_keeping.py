"""Road keeping and stability (issue 15, defect 1): the KPIs against shapely and a hand
computation, the envelope's "avoided" that needs them, and the soft path QP the `limit`
profile's replans fall back on (defect 2) against the jerk-limited stopping distance."""

from __future__ import annotations

import math
import random
from types import SimpleNamespace

import numpy as np
import pytest
from shapely import affinity
from shapely.geometry import box

from controller.path_qp import LateralPathQP, SoftLateralPathQP, lane_change_profile
from mil.campaign import envelope
from mil.campaign.spec import load_campaign
from mil.campaign.store import RunRow
from mil.kpis import compute_kpis
from mil.loop import MODE_CODES, EgoGeometry, Recording
from models.road import RoadSpec

GEOMETRY = EgoGeometry(length=4.8, width=1.85, cg_to_front=2.2, lf=1.4, lr=1.5)
ROAD = RoadSpec(lane_width=3.5, lanes_left=1)  # edges at -1.75 and 5.25 m


def _footprint(x: float, y: float, yaw: float):
    """The ego's rectangle at its pose, built and turned by shapely about the CG."""
    g = GEOMETRY
    rect = box(x + g.cg_to_front - g.length, y - g.width / 2, x + g.cg_to_front, y + g.width / 2)
    return affinity.rotate(rect, yaw, origin=(x, y), use_radians=True)


def _recording(y, yaw, vx, vy, side_slip) -> Recording:
    n = len(y)
    z = np.zeros(n)
    data = {
        "t": np.arange(n) * 0.1,
        "mode": np.full(n, float(MODE_CODES[next(iter(MODE_CODES))])),
        "gap": np.full(n, math.nan),
        "ax": z,
        "ay": z,
        "steering_wheel_angle": z,
        "heading_error": z,
        "x": np.arange(n) * 2.0,
        "y": np.asarray(y, float),
        "yaw": np.asarray(yaw, float),
        "vx": np.asarray(vx, float),
        "vy": np.asarray(vy, float),
        "side_slip": np.asarray(side_slip, float),
    }
    for k in ("L_w", "L_b", "L_s", "ttc_inv"):
        data[k] = np.full(n, math.nan)
    return Recording((), data, (), None, math.inf)


SCENARIO = SimpleNamespace(primary_actor=None, road=ROAD)


@pytest.mark.req("LIM-060")
def test_road_excursion_is_the_turned_footprint_beyond_the_edges_as_shapely_has_it() -> None:
    rng = random.Random(60)
    for _ in range(200):
        y = [rng.uniform(-2.5, 6.0) for _ in range(5)]
        yaw = [rng.uniform(-0.6, 0.6) for _ in range(5)]
        rec = _recording(y, yaw, [20.0] * 5, [0.0] * 5, [0.0] * 5)
        k = compute_kpis(SCENARIO, rec, 0.0, GEOMETRY)
        beyond = 0.0
        for i in range(5):
            _, low, _, high = _footprint(2.0 * i, y[i], yaw[i]).bounds
            beyond = max(beyond, high - ROAD.y_left, ROAD.y_right - low)
        assert k["road_excursion"] == pytest.approx(beyond, abs=1e-9)


@pytest.mark.req("LIM-060")
def test_a_footprint_just_inside_the_edge_is_on_the_road() -> None:
    # straight ahead, the left side 1 mm inside the left edge: 5.25 - 0.925 - 0.001
    on = _recording([4.324], [0.0], [20.0], [0.0], [0.0])
    off = _recording([4.326], [0.0], [20.0], [0.0], [0.0])
    assert compute_kpis(SCENARIO, on, 0.0, GEOMETRY)["road_excursion"] == 0.0
    assert compute_kpis(SCENARIO, off, 0.0, GEOMETRY)["road_excursion"] == pytest.approx(0.001)


@pytest.mark.req("LIM-060")
def test_side_slip_peak_and_spin_flag_by_hand() -> None:
    # 12 degrees at 2 m/s (below 3 m/s: not counted), 8 degrees at 15 m/s, -9.5 at 10 m/s
    slip = [math.radians(a) for a in (12.0, 8.0, -9.5, 1.0)]
    vx, vy = [2.0, 15.0, 10.0, 20.0], [0.0, 0.0, 0.0, 0.0]
    k = compute_kpis(SCENARIO, _recording([0.0] * 4, [0.0] * 4, vx, vy, slip), 0.0, GEOMETRY)
    assert k["max_side_slip"] == pytest.approx(math.radians(9.5))
    assert k["spin"] is False  # 9.5 < 10 degrees
    slip[2] = math.radians(-10.5)
    k = compute_kpis(SCENARIO, _recording([0.0] * 4, [0.0] * 4, vx, vy, slip), 0.0, GEOMETRY)
    assert k["spin"] is True
    assert (
        compute_kpis(SCENARIO, _recording([0.0], [0.0], [9.0], [0.0], [0.0]), 0.0)["road_excursion"]
        is None
    )  # without the ego's geometry: not measured


CAMPAIGN = load_campaign("envelope")


def _row(run_id: int, gap: float, **kpis: object) -> RunRow:
    base = {"collision": False, "min_distance": 1.0, "road_excursion": 0.0, "spin": False}
    verdict = "fail" if kpis.get("collision") else "pass"
    return RunRow(
        "env", run_id, "s", "stationary-high", {"gap": gap}, {**base, **kpis},
        verdict, None, None, 0.0, None, "", 0.0,
    )  # fmt: skip


@pytest.mark.req("LIM-061")
@pytest.mark.parametrize("bad", [{"road_excursion": 0.2}, {"spin": True}, {"collision": True}])
def test_the_envelope_counts_a_run_off_the_road_or_spinning_as_not_avoided(bad) -> None:
    # a stand-in avoids without collision from every gap, but below 1.3x the limit it leaves
    # the road (or spins, or collides): the smallest avoided gap is the smallest above that
    cell0 = envelope.results(CAMPAIGN, [])[0]
    threshold = 1.3 * cell0.gap_limit
    rows: dict[int, RunRow] = {}
    while not (cell := envelope.replay(CAMPAIGN, 0, rows)).finished:
        gap = cell.next_gap
        rows[cell.next_step] = _row(cell.next_step, gap, **({} if gap >= threshold else bad))
    assert cell.gap_min is not None and cell.gap_min >= threshold
    avoided_below = [r for r in rows.values() if r.params["gap"] < threshold]
    assert avoided_below, "the bisection probed below the threshold"
    tol = CAMPAIGN.envelope.tolerance * cell0.gap_limit
    assert cell.gap_min - threshold <= tol + 1e-9


def _bounds(n: int, start: tuple[float, float, float], y_max: float):
    lo = np.tile([-1.75, -6.0, -8.8, -30.0], (n, 1))
    hi = np.tile([y_max, 6.0, 8.8, 30.0], (n, 1))
    lo[0, :3] = hi[0, :3] = start
    lo[-1, 1:3], hi[-1, 1:3] = (-0.05, -0.1), (0.05, 0.1)
    lo[-1, 3] = hi[-1, 3] = 0.0
    return lo, hi


@pytest.mark.req("LIM-062")
def test_the_soft_path_qp_leaves_a_bound_it_cannot_keep_by_the_stopping_distance() -> None:
    n, dt = 51, 0.1
    hard, soft = LateralPathQP(n, dt, 1.0, 1.0, 0.1), SoftLateralPathQP(n, dt, 1.0, 1.0, 0.1)
    t = np.arange(n) * dt
    lo, hi = _bounds(n, (3.0, 6.0, 0.0), 4.0)  # 6 m/s towards a bound 1 m away
    seed = lane_change_profile(t, 0.0, 2.0, 3.0, 3.5)
    assert not hard.solve(lo, hi, seed).solved
    sol = soft.solve(lo, hi, seed)
    assert sol.solved
    # by hand: the deceleration ramps to 8.8 at 30 m/s^3 (0.2933 s: 6 * 0.2933 - 30 *
    # 0.2933^3 / 6 = 1.634 m, the speed down to 6 - 8.8 * 0.2933 / 2 = 4.709 m/s), then
    # 4.709^2 / (2 * 8.8) = 1.260 m at 8.8: the path stops 2.894 m on, 1.894 m past the bound
    ta = 8.8 / 30.0
    ramp = 6.0 * ta - 30.0 * ta**3 / 6.0
    v1 = 6.0 - 8.8 * ta / 2.0
    peak = 3.0 + ramp + v1**2 / (2.0 * 8.8)
    # the samples are 0.1 s apart: the true peak between them is at most v * dt^2 / 8 off
    assert float(np.max(sol.states[:, 0])) == pytest.approx(peak, abs=0.02)


@pytest.mark.req("LIM-062")
def test_the_soft_path_qp_is_the_hard_one_where_that_is_feasible() -> None:
    n, dt = 51, 0.1
    hard, soft = LateralPathQP(n, dt, 1.0, 1.0, 0.1), SoftLateralPathQP(n, dt, 1.0, 1.0, 0.1)
    t = np.arange(n) * dt
    lo, hi = _bounds(n, (0.0, 0.0, 0.0), 4.0)
    lo[10:, 0] = 2.5  # an obstacle to pass from 1 s on
    seed = lane_change_profile(t, 0.0, 2.0, 0.0, 3.2)
    a, b = hard.solve(lo, hi, seed), soft.solve(lo, hi, seed)
    assert a.solved and b.solved
    assert np.max(np.abs(a.states[:, 0] - b.states[:, 0])) < 1e-3
    assert b.objective == pytest.approx(a.objective, rel=1e-3)


@pytest.mark.req("LIM-063")
def test_a_plan_from_scratch_holds_its_lateral_acceleration_over_the_steer_delay() -> None:
    import dataclasses

    from controller_fakes import stopped_car

    from controller.planner import EvasionPlannerQP
    from controller.types import RoadInfo
    from controller.vehicle import VehicleConfig
    from mil.benchmarks.planner import ego_state
    from mil.controller_files import load_profile

    limit, vehicle, road = load_profile("limit").planner, VehicleConfig(), RoadInfo(3.5, 1, 0, 1.0)
    assert limit.steer_delay == 0.15 and limit.soft_replan
    assert load_profile("paper").planner.steer_delay == 0.0
    assert not load_profile("r152").planner.soft_replan
    speed, gap = 25.0, 40.0
    planner = EvasionPlannerQP(limit, vehicle)
    result = planner.plan(ego_state(speed, vehicle), (stopped_car(gap),), road)
    assert result.feasible
    best = min((c for c in planner.candidates if c.solution), key=lambda c: c.solution.objective)
    ay = best.solution.states[:, 2]  # reference point A's, from the straight-ahead start 0
    t = planner.t_rel
    jerk = planner._jerk_limit(speed)
    held = t <= limit.steer_delay + 1e-9
    assert np.all(np.abs(ay[held]) <= 1e-3)  # samples 0 and 0.1 s: still straight ahead
    ramp = jerk * np.maximum(t - limit.steer_delay, 0.0)
    assert np.all(np.abs(ay) <= ramp + 1e-3)
    assert np.max(np.abs(ay)) > 2.0  # and then it does steer (4.2 m/s^2 this far ahead)
    # without the delay the same plan steers at once: by 0.1 s a_y is up to jerk * 0.1
    free = EvasionPlannerQP(dataclasses.replace(limit, steer_delay=0.0), vehicle)
    assert free.plan(ego_state(speed, vehicle), (stopped_car(gap),), road).feasible
    first = min((c for c in free.candidates if c.solution), key=lambda c: c.solution.objective)
    assert abs(first.solution.states[1, 2]) > 0.1
