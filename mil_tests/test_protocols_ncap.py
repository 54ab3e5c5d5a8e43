"""Euro NCAP car-to-car rear, pedestrian and oncoming scenarios in closed loop (r152 profile).

The protocols score the relative impact speed and whether the collision was avoided; each test
records both as JUnit properties (`impact_speed_kmh`, `avoided`) and requires the avoidance, the
full score.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from protocol_runs import run_point, run_shared

from mil import protocols
from mil.protocols import ProtocolPoint, impact_problem
from mil.runner import run_scenario

PROFILE = "r152"


def avoided(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    kpis = run_point(point, fmu_path, PROFILE, request)
    problem = impact_problem(point, kpis)
    assert problem is None, f"{problem} (manoeuvre {kpis['maneuver']})"


@pytest.mark.req("NCAP-001")
@pytest.mark.parametrize("point", protocols.ncap_ccrs(), ids=str)
def test_ccrs(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("NCAP-002")
@pytest.mark.parametrize("point", protocols.ncap_ccrm(), ids=str)
def test_ccrm(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("NCAP-003")
@pytest.mark.parametrize("point", protocols.ncap_ccrb(), ids=str)
def test_ccrb(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("NCAP-004")
@pytest.mark.parametrize("point", protocols.ncap_cpna(), ids=str)
def test_cpna(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("NCAP-005")
@pytest.mark.parametrize("point", protocols.ncap_cpfa(), ids=str)
def test_cpfa(point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("NCAP-006")
@pytest.mark.parametrize("point", protocols.ncap_oncoming(), ids=str)
def test_oncoming_drift(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    avoided(point, fmu_path, request)


@pytest.mark.req("PROT-002")
def test_reused_controller_matches_a_fresh_one(fmu_path: Path) -> None:
    """A steering run on the shared controller, then a braking run: as on a fresh controller."""
    run_shared(protocols.ncap_oncoming()[-1], fmu_path, PROFILE)
    point = protocols.ncap_ccrs()[9]
    reused = run_shared(point, fmu_path, PROFILE)
    fresh = run_scenario(point.scenario(), fmu_path=fmu_path, profile=PROFILE, plots=False)
    assert reused.kpis["maneuver"] == "brake"  # a different manoeuvre than the run before
    assert {k: v for k, v in reused.kpis.items() if k != "wall_time"} == {
        k: v for k, v in fresh.kpis.items() if k != "wall_time"
    }
    assert reused.timeseries.keys() == fresh.timeseries.keys()
    for name, series in fresh.timeseries.items():
        assert np.array_equal(reused.timeseries[name], series, equal_nan=True), name
