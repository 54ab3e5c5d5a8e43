"""False-positive cases in closed loop: nothing threatens the ego, so the controller must not act.

"Acting" is braking, steering or pre-crash braking; a warning is tolerated (the issue asks for no
braking or steering intervention), except in UN R152's false reaction test, which forbids it.
Both profiles must hold: a false positive is a fault of the logic, not of its tuning.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from protocol_runs import run_point

from mil import protocols

PROFILES = ("paper", "r152")
QUIET = ("none", "warn")


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize(
    "case",
    [
        pytest.param("fp-next-lane-car", marks=pytest.mark.req("FP-001")),
        pytest.param("fp-kerb-pedestrian", marks=pytest.mark.req("FP-002")),
        pytest.param("fp-gentle-lead", marks=pytest.mark.req("FP-003")),
        pytest.param("fp-oncoming-in-lane", marks=pytest.mark.req("FP-004")),
    ],
)
def test_no_intervention(
    case: str, profile: str, fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    kpis = run_point(protocols.as_is(case), fmu_path, profile, request)
    assert not kpis["collision"]
    assert kpis["maneuver"] in QUIET, f"{case} ({profile}): {kpis['first_intervention']}"


@pytest.mark.req("R152-008")
def test_r152_false_reaction_passing_between_parked_cars(
    fmu_path: Path, request: pytest.FixtureRequest
) -> None:
    point = protocols.as_is(protocols.R152_FALSE_REACTION)
    kpis = run_point(point, fmu_path, "r152", request)
    assert not kpis["collision"]
    assert kpis["maneuver"] == "none", f"first intervention: {kpis['first_intervention']}"
