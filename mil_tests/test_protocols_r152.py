"""UN R152 (M1) car-to-car and car-to-pedestrian tests in closed loop with the r152 profile.

Each test checks every criterion of its run and reports them together, so a run is simulated
once (the suite runs under pytest-xdist, where a shared cache would not be shared).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from protocol_runs import run_point

from mil import protocols
from mil.protocols import ProtocolPoint, impact_problem

PROFILE = "r152"
CAR_WARNING_LEAD = 0.8  # s, UN R152 para. 5.2.1.1


def car_warning_problem(point: ProtocolPoint, kpis: dict) -> str | None:
    lead = kpis["warning_lead_time"]
    if kpis["trigger"] is None:
        return f"{point}: no emergency intervention (manoeuvre {kpis['maneuver']})"
    if lead is None or lead < CAR_WARNING_LEAD:
        return f"{point}: warning lead time {lead} s, at least {CAR_WARNING_LEAD} s required"
    return None


def pedestrian_warning_problem(point: ProtocolPoint, kpis: dict) -> str | None:
    if kpis["trigger"] is None:
        return f"{point}: no emergency intervention (manoeuvre {kpis['maneuver']})"
    if not kpis["warning_lead_time"]:  # 0 s: the intervention came without a warning
        first = kpis["first_intervention"]
        return f"{point}: no warning before the emergency intervention (first: {first})"
    return None


def check(*problems: str | None) -> None:
    found = [p for p in problems if p]
    assert not found, "; ".join(found)


def _split(points: list[ProtocolPoint]) -> tuple[list[ProtocolPoint], list[ProtocolPoint]]:
    return [p for p in points if p.max_impact_kmh == 0], [p for p in points if p.max_impact_kmh]


STATIONARY_AVOID, STATIONARY_REDUCE = _split(protocols.r152_car_stationary())
PEDESTRIAN_AVOID, PEDESTRIAN_REDUCE = _split(protocols.r152_pedestrian())


@pytest.mark.req("R152-001", "R152-004")
@pytest.mark.parametrize("point", STATIONARY_AVOID, ids=str)
def test_stationary_car_target_no_impact(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    check(impact_problem(point, kpis), car_warning_problem(point, kpis))


@pytest.mark.req("R152-002", "R152-004")
@pytest.mark.parametrize("point", STATIONARY_REDUCE, ids=str)
def test_stationary_car_target_impact_speed_limit(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    check(impact_problem(point, kpis), car_warning_problem(point, kpis))


@pytest.mark.req("R152-003", "R152-004")
@pytest.mark.parametrize("point", protocols.r152_car_moving(), ids=str)
def test_moving_car_target_no_impact(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    check(impact_problem(point, kpis), car_warning_problem(point, kpis))


@pytest.mark.req("R152-005", "R152-007")
@pytest.mark.parametrize("point", PEDESTRIAN_AVOID, ids=str)
def test_crossing_pedestrian_no_impact(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    check(impact_problem(point, kpis), pedestrian_warning_problem(point, kpis))


@pytest.mark.req("R152-006", "R152-007")
@pytest.mark.parametrize("point", PEDESTRIAN_REDUCE, ids=str)
def test_crossing_pedestrian_impact_speed_limit(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    check(impact_problem(point, kpis), pedestrian_warning_problem(point, kpis))


def limits(points: list[ProtocolPoint]) -> dict[float, float]:
    """Subject speed (km/h, from the scenario as loaded) -> allowed relative impact speed."""
    return {round(3.6 * p.scenario().ego.speed, 9): p.max_impact_kmh for p in points}


@pytest.mark.req("PROT-001")
def test_the_tables_are_the_regulations() -> None:
    """The grids carry UN R152's table values (paras. 5.2.1.4 and 5.2.2.4), typed in here again."""
    stationary = {10: 0, 20: 0, 30: 0, 40: 0, 42: 10, 45: 15, 50: 25, 55: 30, 60: 35}
    pedestrian = {20: 0, 30: 0, 35: 20, 40: 25, 45: 30, 50: 35, 55: 40, 60: 45}
    assert limits(protocols.r152_car_stationary()) == stationary
    assert limits(protocols.r152_pedestrian()) == pedestrian
    assert limits(protocols.r152_car_moving()) == {30: 0, 40: 0, 50: 0, 60: 0}
