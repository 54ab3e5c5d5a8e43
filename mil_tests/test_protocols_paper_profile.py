"""UN R152 points in closed loop with the `paper` profile, judged by `mil protocols`' criteria.

The paper's logic meets R152's impact-speed and warning criteria, but brakes first at its
a_min = 4 m/s^2 (controller/profiles/paper.toml), below the 5 m/s^2 the r152 profile takes from
R152: each run must show exactly that shortfall, so the generated listing (`mil protocols`) and
this documented expectation cannot part silently.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from protocol_runs import run_shared

from mil import protocol_compliance as pc
from mil import protocols
from mil.protocols import ProtocolPoint

PROFILE = "paper"
PAPER_A_MIN = 4.0  # m/s^2, controller/profiles/paper.toml [decision] a_min
SHORTFALL = "CA-DEC-012"  # the only requirement `paper` is documented to miss on these points


def _criteria_of(point: ProtocolPoint) -> list[pc.Criterion]:
    return [c for c in pc.R152_CRITERIA if str(point) in {str(p) for p in c.points()}]


def _param(point: ProtocolPoint):
    ids = [c.req for c in _criteria_of(point)]
    return pytest.param(point, marks=pytest.mark.req(*ids, "PROT-003"), id=str(point))


@pytest.mark.parametrize("point", [_param(p) for p in pc.r152_points()])
def test_paper_meets_r152_but_brakes_below_5(
    point: ProtocolPoint, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    result = run_shared(point, fmu_path, PROFILE)
    run = pc.measure(point, result)
    request.node.user_properties += [
        ("impact_speed_kmh", f"{run.impact_speed_kmh:.2f}"),
        ("warning_lead_time", str(run.warning_lead_time)),
        ("min_brake_demand", str(run.min_brake_demand)),
    ]
    problems = {c.req: c.check(run) for c in _criteria_of(point)}
    missed = {req: why for req, why in problems.items() if why is not None}
    assert set(missed) == {SHORTFALL}, missed
    assert run.min_brake_demand == pytest.approx(PAPER_A_MIN, abs=1e-9)
    assert "4.00 m/s^2" in missed[SHORTFALL] and "at least 5 m/s^2" in missed[SHORTFALL]
    assert run.warning_lead_time is not None and run.warning_lead_time >= 0.8


@pytest.mark.req("R152-008", "PROT-003")
def test_paper_passes_between_parked_cars_silently(fmu_path: Path) -> None:
    point = protocols.as_is(protocols.R152_FALSE_REACTION)
    run = pc.measure(point, run_shared(point, fmu_path, PROFILE))
    assert (run.collision, run.maneuver) == (False, "none")


def _run(point: str, **kw) -> pc.PointRun:
    base = dict(
        point=point,
        max_impact_kmh=0.0,
        collision=False,
        impact_speed_kmh=0.0,
        maneuver="brake",
        emergency=True,
        first_mode="warn",
        warning_lead_time=1.2,
        min_brake_demand=5.0,
    )
    return pc.PointRun(**(base | kw))


@pytest.mark.req("PROT-003")
def test_listing_names_every_requirement_and_each_shortfall_with_its_reason() -> None:
    """Synthetic runs: one too fast, one warned late, the rest clean."""
    runs = {str(p): _run(str(p), max_impact_kmh=p.max_impact_kmh) for p in pc.r152_points()}
    fast, late = "r152-car-stationary[50kmh-100%]", "r152-car-moving[30kmh-100%]"
    runs[fast] = _run(fast, max_impact_kmh=25.0, collision=True, impact_speed_kmh=26.0)
    runs[late] = _run(late, warning_lead_time=0.5)
    results = pc.verdicts(runs, pc.R152_CRITERIA)
    assert [v.req for v in results] == [c.req for c in pc.R152_CRITERIA]
    missed = {v.req: v.reasons for v in results if not v.met}
    assert missed == {
        "R152-002": (f"{fast}: impact at 26.0 km/h relative, allowed 25 km/h",),
        "R152-004": (f"{late}: warning lead time 0.50 s, at least 0.8 s required",),
    }
    text = pc.render_markdown("paper", results)
    assert "6 of 8 requirements met." in text
    assert all(f"| {c.req} |" in text for c in pc.R152_CRITERIA)
    assert f"  - {fast}: impact at 26.0 km/h relative" in text
    page = pc.render_html("paper", results)
    assert page.count("not met</td>") == 2
