"""OpenSCENARIO files in the shapes test catalogs use, written with scenariogeneration, run on the
bench: the actors' recorded positions against kinematics worked out here by hand (0.05 m)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scenariogeneration import xosc

from mil.runner import run_scenario
from mil.scenario import load_scenario
from mil_tests import xosc_builders as b

TOL = 0.05  # m


def _run(path: Path, overrides: dict | None = None):
    return run_scenario(load_scenario(path, overrides), plots=False)


def _ego_ref_x(ts: dict) -> np.ndarray:
    """The ego's OpenSCENARIO reference point (rear axle), road x, from its recorded front."""
    return ts["x_front"] - b.EGO_REF_TO_FRONT


# ---- a pedestrian started by a distance condition
def _crossing(tmp_path: Path) -> tuple[Path, float]:
    road = b.write_road(tmp_path / "road.xodr")
    x_p = 3.8 + 70.0  # 70 m ahead of the ego front at the start, world x
    ents = xosc.Entities()
    ents.add_scenario_object("Ego", b.ego_vehicle())
    ents.add_scenario_object("walker", b.pedestrian())
    init = xosc.Init()
    init.add_init_action("Ego", xosc.TeleportAction(xosc.WorldPosition(0, 0, 0, 0)))
    init.add_init_action("Ego", b.step_speed(50 / 3.6))
    init.add_init_action(
        "walker", xosc.TeleportAction(xosc.WorldPosition(x_p, -6.0, 0, math.pi / 2))
    )
    init.add_init_action("walker", b.step_speed(0.0))
    near = xosc.DistanceCondition(
        40.0,
        xosc.Rule.lessThan,
        xosc.WorldPosition(x_p, 0.0, 0, 0),
        freespace=False,
        distance_type=xosc.RelativeDistanceType.longitudinal,
        coordinate_system=xosc.CoordinateSystem.entity,
    )
    trig = xosc.EntityTrigger("near", 0, xosc.ConditionEdge.none, near, "Ego")
    walk = b.event("walk", trig, b.step_speed(1.5))
    path = b.write_scenario(
        tmp_path / "crossing.xosc", ents, init, [b.story("walker", walk)], 7.0, road.name
    )
    return path, x_p


@pytest.mark.req("OSC-004")
def test_pedestrian_started_by_a_distance_condition(tmp_path: Path) -> None:
    path, x_p = _crossing(tmp_path)
    ts = _run(path).timeseries
    t, y = ts["t"], ts["walker.y"]
    # the condition: the ego's reference point (rear axle) less than 40 m before x_p
    x_p_bench = x_p - b.EGO_REF_TO_FRONT  # the ego front starts at world 3.8, bench 0
    fired = np.nonzero(x_p_bench - _ego_ref_x(ts) < 40.0)[0][0]
    t0 = t[fired]
    # by hand at a constant 50 km/h: the rear axle, 3.8 m behind the front bumper, has to come
    # within 40 m of her line 70 m ahead of the front: (70 + 3.8 - 40) / 13.889 = 2.43 s
    assert t0 == pytest.approx((70.0 + 3.8 - 40.0) / (50 / 3.6), abs=0.02)
    expected = np.where(t <= t0, -6.0, -6.0 + 1.5 * (t - t0))
    assert np.max(np.abs(y - expected)) < TOL
    assert np.max(np.abs(ts["walker.x"] - x_p_bench)) < 1e-9  # she walks straight across


# ---- a pedestrian timed by SynchronizeAction to a 25 % impact point
@pytest.mark.req("OSC-005")
def test_pedestrian_synchronised_to_the_25_percent_impact_point(tmp_path: Path) -> None:
    road = b.write_road(tmp_path / "road.xodr")
    v_ego, v_ped = 40 / 3.6, 5 / 3.6
    x_impact = 3.8 + 80.0  # the ego front reaches world x 83.8 after 80 m
    y_impact = -b.EGO_WIDTH / 2 + 0.25 * b.EGO_WIDTH  # 25 % of the width from the near side
    y0 = y_impact - 4.0  # she waits 4 m from her impact point
    ents = xosc.Entities()
    ents.add_scenario_object("Ego", b.ego_vehicle())
    ents.add_scenario_object("walker", b.pedestrian())
    init = xosc.Init()
    init.add_init_action("Ego", xosc.TeleportAction(xosc.WorldPosition(0, 0, 0, 0)))
    init.add_init_action("Ego", b.step_speed(v_ego))
    x_ped = x_impact + 0.3  # her centre when her near side touches the bumper line
    init.add_init_action(
        "walker", xosc.TeleportAction(xosc.WorldPosition(x_ped, y0, 0, math.pi / 2))
    )
    sync = xosc.SynchronizeAction(
        "Ego",
        xosc.WorldPosition(x_impact - b.EGO_REF_TO_FRONT, 0, 0, 0),  # the ego's reference point
        xosc.WorldPosition(x_ped, y_impact, 0, math.pi / 2),
        final_speed=xosc.AbsoluteSpeed(v_ped),
    )
    go = xosc.ValueTrigger(
        "go", 0, xosc.ConditionEdge.none, xosc.SimulationTimeCondition(0, xosc.Rule.greaterOrEqual)
    )
    path = b.write_scenario(
        tmp_path / "sync.xosc",
        ents,
        init,
        [b.story("walker", b.event("sync", go, sync))],
        8.0,
        road.name,
    )
    ts = _run(path).timeseries
    t, y = ts["t"], ts["walker.y"]
    # by hand at a constant ego speed she starts 4 m / v_ped = 2.88 s before the ego's 7.2 s
    t_arrive = 80.0 / v_ego
    t_start = t_arrive - 4.0 / v_ped
    moving = np.nonzero(np.abs(y - y0) > 1e-9)[0][0]
    assert t[moving - 1] == pytest.approx(t_start, abs=0.02)
    ts_start = t[moving - 1]
    expected = np.where(t <= ts_start, y0, y0 + v_ped * (t - ts_start))
    assert np.max(np.abs(y - expected)) < TOL
    # and so she would be at her impact point when the ego's front reached its own
    assert y0 + v_ped * (t_arrive - ts_start) == pytest.approx(y_impact, abs=TOL)


# ---- a cut-in by LaneChangeAction, triggered by time headway
@pytest.mark.req("OSC-006")
def test_cut_in_by_lane_change_on_time_headway(tmp_path: Path) -> None:
    road = b.write_road(tmp_path / "road.xodr", left=0, right=1)
    v_ego, v_cut = 20.0, 15.0
    ents = xosc.Entities()
    ents.add_scenario_object("Ego", b.ego_vehicle())
    ents.add_scenario_object("cutter", b.car("cutter"))
    init = xosc.Init()
    init.add_init_action("Ego", xosc.TeleportAction(xosc.WorldPosition(0, 0, 0, 0)))
    init.add_init_action("Ego", b.step_speed(v_ego))
    x0 = 3.8 + 40.0 + 2.25  # its rear 40 m ahead of the ego front, in lane -2
    init.add_init_action("cutter", xosc.TeleportAction(xosc.LanePosition(x0 + 200.0, 0, -2, 0)))
    init.add_init_action("cutter", b.step_speed(v_cut))
    headway = xosc.TimeHeadwayCondition(
        "cutter",
        1.2,
        xosc.Rule.lessThan,
        freespace=True,
        distance_type=xosc.RelativeDistanceType.longitudinal,
        coordinate_system=xosc.CoordinateSystem.entity,
    )
    trig = xosc.EntityTrigger("close", 0, xosc.ConditionEdge.rising, headway, "Ego")
    change = xosc.AbsoluteLaneChangeAction(
        -1,
        xosc.TransitionDynamics(xosc.DynamicsShapes.sinusoidal, xosc.DynamicsDimension.time, 3.0),
    )
    path = b.write_scenario(
        tmp_path / "cutin.xosc",
        ents,
        init,
        [b.story("cutter", b.event("cut", trig, change))],
        8.0,
        road.name,
    )
    ts = _run(path).timeseries
    t, x, y = ts["t"], ts["cutter.x"], ts["cutter.y"]
    x_centre = x0 - 3.8  # bench frame: the ego front starts at x = 0
    assert np.max(np.abs(x - (x_centre + v_cut * t))) < TOL
    # the condition: gap / ego speed below 1.2 s, from the recorded ego
    gap = (x - 2.25) - ts["x_front"]
    fired = np.nonzero(gap / np.hypot(ts["vx"], ts["vy"]) < 1.2)[0][0]
    t0 = t[fired]
    # by hand at constant speeds: gap 40 - 5 t = 1.2 * 20 -> t = 3.2 s
    assert t0 == pytest.approx(3.2, abs=0.02)
    tau = np.clip((t - t0) / 3.0, 0.0, 1.0)
    expected = -3.5 + 3.5 * 0.5 * (1 - np.cos(np.pi * tau))
    assert np.max(np.abs(y - expected)) < TOL
    assert y[-1] == pytest.approx(0.0, abs=1e-9)
