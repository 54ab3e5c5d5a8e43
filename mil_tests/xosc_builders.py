"""OpenSCENARIO test files written with scenariogeneration, in the shapes test catalogs use.

World frame of every file: a straight road along x whose lane -1 is centred on y = 0 (reference
line at y = 1.75), the ego (the bench's sedan: 4.85 m long, rear axle 3.8 m behind its front
bumper) with its reference point at the rear axle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from scenariogeneration import xodr, xosc

EGO_REF_TO_FRONT = 3.8  # sedan: lr + cg_to_front
EGO_LENGTH, EGO_WIDTH = 4.85, 1.85
EGO_CX = EGO_REF_TO_FRONT - EGO_LENGTH / 2  # bounding-box centre ahead of the rear axle
LANE = 3.5


def write_road(path: Path, left: int = 1, right: int = 0) -> Path:
    road = xodr.create_road(
        xodr.Line(1000.0), id=0, left_lanes=left, right_lanes=1 + right, lane_width=LANE
    )
    road.planview.set_start_point(-200.0, LANE / 2, 0.0)
    odr = xodr.OpenDrive("test road")
    odr.add_road(road)
    odr.adjust_roads_and_lanes()
    odr.write_xml(str(path))
    return path


def axles() -> tuple[Any, Any]:
    return xosc.Axle(0.5, 0.62, 1.58, 2.85, 0.31), xosc.Axle(0.0, 0.62, 1.58, 0.0, 0.31)


def ego_vehicle() -> Any:
    box = xosc.BoundingBox(EGO_WIDTH, EGO_LENGTH, 1.5, EGO_CX, 0.0, 0.75)
    return xosc.Vehicle("sedan", xosc.VehicleCategory.car, box, *axles(), 70, 10, 12)


def car(name: str, length: float = 4.5, width: float = 1.9, cx: float = 0.0) -> Any:
    box = xosc.BoundingBox(width, length, 1.5, cx, 0.0, 0.75)
    return xosc.Vehicle(name, xosc.VehicleCategory.car, box, *axles(), 70, 10, 12)


def pedestrian(name: str = "adult") -> Any:
    box = xosc.BoundingBox(0.6, 0.4, 1.8, 0.0, 0.0, 0.9)
    return xosc.Pedestrian(name, 75, xosc.PedestrianCategory.pedestrian, box)


def step_speed(v: Any) -> Any:
    return xosc.AbsoluteSpeedAction(
        v, xosc.TransitionDynamics(xosc.DynamicsShapes.step, xosc.DynamicsDimension.time, 0)
    )


def stop_at(t: float) -> Any:
    return xosc.ValueTrigger(
        "stop",
        0,
        xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(t, xosc.Rule.greaterThan),
        "stop",
    )


def event(name: str, trigger: Any, *actions: Any) -> Any:
    ev = xosc.Event(name, xosc.Priority.override)
    ev.add_trigger(trigger)
    for i, a in enumerate(actions):
        ev.add_action(f"{name}-{i}", a)
    return ev


def story(actor: str, *events: Any) -> Any:
    man = xosc.Maneuver(f"{actor}-maneuver")
    for e in events:
        man.add_event(e)
    group = xosc.ManeuverGroup(f"{actor}-group")
    group.add_actor(actor)
    group.add_maneuver(man)
    start = xosc.ValueTrigger(
        "act-start",
        0,
        xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(0, xosc.Rule.greaterOrEqual),
    )
    act = xosc.Act(f"{actor}-act", start)
    act.add_maneuver_group(group)
    s = xosc.Story(f"{actor}-story")
    s.add_act(act)
    return s


def write_scenario(
    path: Path,
    entities: Any,
    init: Any,
    stories: list[Any],
    duration: float,
    road: str,
    params: Any = None,
    catalog: Any = None,
    variables: Any = None,
) -> Path:
    board = xosc.StoryBoard(init, stop_at(duration))
    for s in stories:
        board.add_story(s)
    scenario = xosc.Scenario(
        path.stem,
        "mil-bench tests",
        params or xosc.ParameterDeclarations(),
        entities,
        board,
        xosc.RoadNetwork(roadfile=road),
        catalog or xosc.Catalog(),
        osc_minor_version=2,
        variable_declaration=variables,
    )
    scenario.write_xml(str(path))
    return path
