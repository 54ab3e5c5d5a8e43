"""Protocol test points set up what the protocols prescribe, checked open loop.

Each point's scenario is loaded through the bench (file + overrides), its actors are propagated
with the bench's own kinematics and the ego drives straight on at its start speed (nobody
reacts); footprint contact is looked for every 2 ms. The expected contact times, positions and
overlaps are worked out here from the protocols' definitions, not taken from `mil.protocols`.
"""

from __future__ import annotations

import math

import pytest

from controller.vehicle import VehicleConfig
from mil import protocols
from mil.collision import corners, intersect
from mil.scenario import Scenario
from models.actors import Actor

EGO = VehicleConfig()
STEP = 0.002  # s
TTC = 6.0  # s, the protocols' start: the would-be impact 6 s after it


def open_loop(scenario: Scenario) -> tuple[float | None, dict[str, tuple[float, float]], dict]:
    """First contact time (None: none), the actors' (x, y) then, and the smallest clearances."""
    actors = [Actor(a) for a in scenario.actors]
    v, y0 = scenario.ego.speed, scenario.ego.y
    clearance = {a.spec.name: math.inf for a in actors}
    min_gap = {a.spec.name: math.inf for a in actors}
    t = 0.0
    while t <= scenario.duration:
        front = v * t
        ego = corners(front - 0.5 * EGO.length, y0, 0.0, EGO.length, protocols.EGO_WIDTH)
        for a in actors:
            a.update(t, a.near_face_x() - front)
            s = a.state
            reach = 0.5 * (EGO.length + a.spec.length + a.spec.width)
            near = abs(s.x - (front - 0.5 * EGO.length)) < reach
            min_gap[a.spec.name] = min(min_gap[a.spec.name], a.near_face_x() - front)
            if not near:
                continue
            box = corners(s.x, s.y, s.heading, a.spec.length, a.spec.width)
            if intersect(ego, box):
                return t, {b.spec.name: (b.state.x, b.state.y) for b in actors}, clearance
            if abs(s.x - (front - 0.5 * EGO.length)) < 0.5 * (EGO.length + a.spec.length):
                side = min(abs(py - y0) for _, py in box) - 0.5 * protocols.EGO_WIDTH
                clearance[a.spec.name] = min(clearance[a.spec.name], side)
        for a in actors:
            a.advance(STEP)
        t += STEP
    return None, {}, {"clearance": clearance, "gap": min_gap}


def overlap(ego_y: float, target_y: float, target_width: float) -> float:
    lo = max(ego_y - 0.5 * protocols.EGO_WIDTH, target_y - 0.5 * target_width)
    hi = min(ego_y + 0.5 * protocols.EGO_WIDTH, target_y + 0.5 * target_width)
    return max(0.0, hi - lo)


CAR_POINTS = protocols.r152_car_stationary() + protocols.r152_car_moving()
CAR_POINTS += protocols.ncap_ccrs() + protocols.ncap_ccrm()


@pytest.mark.req("PROT-001")
@pytest.mark.parametrize("point", CAR_POINTS, ids=str)
def test_car_target_met_after_6_s_with_its_overlap(point: protocols.ProtocolPoint) -> None:
    scenario = point.scenario()
    t, where, _ = open_loop(scenario)
    assert t == pytest.approx(TTC, abs=2 * STEP)
    target = scenario.actor("target")
    label_overlap = point.label.split("kmh-")[1].rstrip("%")
    expected = 1.0 if label_overlap == "100" else 0.5
    assert overlap(0.0, where["target"][1], target.width) == pytest.approx(
        expected * protocols.EGO_WIDTH, abs=1e-9
    )
    if expected < 1.0:
        assert math.copysign(1.0, where["target"][1]) == (1.0 if label_overlap[0] == "+" else -1.0)
    speed_kmh = 3.6 * scenario.ego.speed
    assert f"{speed_kmh:.6g}kmh" == point.label.split("-")[0]  # the label tells the truth
    expected_target_kmh = 20.0 if point.protocol in ("r152-car-moving", "ncap-ccrm") else 0.0
    assert 3.6 * target.speed == pytest.approx(expected_target_kmh, abs=1e-9)


@pytest.mark.req("PROT-001")
@pytest.mark.parametrize("point", protocols.ncap_ccrb(), ids=str)
def test_ccrb_target_brakes_and_is_hit_when_kinematics_say(point: protocols.ProtocolPoint) -> None:
    scenario = point.scenario()
    target = scenario.actor("target")
    v = scenario.ego.speed
    assert 3.6 * v == pytest.approx(50.0) and target.speed == v
    headway = target.x - 0.5 * target.length
    decel = -target.events[0].accel
    assert (headway, decel) in {(12.0, 2.0), (12.0, 6.0), (40.0, 2.0), (40.0, 6.0)}
    # Ego at v, target from v braking at `decel` from t = 1 s: the gap shrinks by
    # decel*(t-1)^2/2 until the target stops (v^2/(2 decel) closed), then by v per second.
    closed_at_stop = v * v / (2 * decel)
    if headway <= closed_at_stop:
        expected = 1.0 + math.sqrt(2 * headway / decel)
    else:
        expected = 1.0 + v / decel + (headway - closed_at_stop) / v
    t, where, _ = open_loop(scenario)
    assert t == pytest.approx(expected, abs=2 * STEP)
    assert t <= scenario.duration - protocols.AFTER_IMPACT + 2 * STEP


PEDESTRIAN_CASES = (
    [(p, 0.0, 5.0) for p in protocols.r152_pedestrian()]
    + [(p, -0.25 * protocols.EGO_WIDTH, 5.0) for p in protocols.ncap_cpna() if "25%" in p.label]
    + [(p, 0.25 * protocols.EGO_WIDTH, 5.0) for p in protocols.ncap_cpna() if "75%" in p.label]
    + [(p, 0.0, 8.0) for p in protocols.ncap_cpfa()]
)


@pytest.mark.req("PROT-001")
@pytest.mark.parametrize(
    ("point", "impact_y", "walk_kmh"), PEDESTRIAN_CASES, ids=[str(c[0]) for c in PEDESTRIAN_CASES]
)
def test_pedestrian_reaches_the_impact_point_with_the_ego(
    point: protocols.ProtocolPoint, impact_y: float, walk_kmh: float
) -> None:
    scenario = point.scenario()
    ped = scenario.actor("pedestrian")
    assert 3.6 * ped.speed == pytest.approx(walk_kmh)
    from_right = point.protocol != "ncap-cpfa"
    assert math.sin(ped.heading) == pytest.approx(1.0 if from_right else -1.0)
    assert (
        (ped.y < -0.5 * protocols.EGO_WIDTH) if from_right else (ped.y > 0.5 * protocols.EGO_WIDTH)
    )
    t, where, _ = open_loop(scenario)
    assert t == pytest.approx(TTC, abs=2 * STEP)
    assert where["pedestrian"][1] == pytest.approx(impact_y, abs=ped.speed * 2 * STEP)


@pytest.mark.req("PROT-001")
@pytest.mark.parametrize("point", protocols.ncap_oncoming(), ids=str)
def test_oncoming_car_drifts_1_m_across_and_meets_the_ego(point: protocols.ProtocolPoint) -> None:
    scenario = point.scenario()
    car = scenario.actor("oncoming")
    assert car.speed == pytest.approx(scenario.ego.speed)
    assert math.cos(car.heading) == pytest.approx(-1.0)
    assert scenario.sensor.range >= car.x + 0.5 * car.length  # seen from the start
    t, where, _ = open_loop(scenario)
    assert t == pytest.approx(4.5, abs=2 * STEP)
    centre_line = 0.5 * scenario.road.lane_width
    near_side = where["oncoming"][1] - 0.5 * car.width
    assert centre_line - near_side == pytest.approx(1.0, abs=1e-9)
    start_near_side = car.y - 0.5 * car.width
    assert 0.0 < centre_line - start_near_side < 1.0  # it starts less than 1 m across


@pytest.mark.req("PROT-001")
@pytest.mark.parametrize(
    ("name", "actor", "min_clearance", "min_gap"),
    [
        ("fp-next-lane-car", "neighbour", 1.5, None),
        ("fp-kerb-pedestrian", "pedestrian", 1.5, None),
        ("fp-oncoming-in-lane", "oncoming", 1.5, None),
        ("fp-gentle-lead", "lead", None, 45.0),
        ("fp-r152-passing-between", "left", 2.25 - 0.5 * protocols.EGO_WIDTH - 1e-9, None),
        ("fp-r152-passing-between", "right", 2.25 - 0.5 * protocols.EGO_WIDTH - 1e-9, None),
    ],
)
def test_false_positive_cases_never_touch_a_passive_ego(
    name: str, actor: str, min_clearance: float | None, min_gap: float | None
) -> None:
    scenario = protocols.as_is(name).scenario()
    t, _, margins = open_loop(scenario)
    assert t is None
    if min_clearance is not None:
        assert min_clearance <= margins["clearance"][actor] < math.inf  # passed alongside
    if min_gap is not None:
        assert margins["gap"][actor] >= min_gap
