"""The `limit` profile on the plant: evasions at the friction limit (issue 15, acceptance 3), its
last point against the plant's own (acceptance 4), campaigns and the envelope's clearance."""

from __future__ import annotations

import random

import numpy as np
import pytest

from common.constants import G
from mil.campaign import envelope
from mil.campaign.spec import load_campaign
from mil.campaign.store import RunRow

CAMPAIGN = load_campaign("envelope")
SPEC = CAMPAIGN.envelope
ROAD = (-1.75, 5.25)  # stationary-high: a 3.5 m ego lane and one lane to its left
HALF_WIDTH = 0.925  # m, the sedan


def _run(mu: float, v: float, gap: float):
    from mil.runner import run_scenario
    from mil.whatif.last_point_check import cell_scenario

    scenario = cell_scenario(SPEC, mu, v, gap)
    return run_scenario(scenario, profile="limit", plots=False, reference=False)


def _avoided(kpis: dict) -> bool:
    """As the envelope counts it: no collision, the footprint on the road, no spin."""
    return not kpis["collision"] and kpis["road_excursion"] == 0.0 and not kpis["spin"]


def _smallest_avoided(mu: float, v: float, resolution: float = 0.5):
    """The run at the smallest avoided reveal gap, bisected between the point-mass limit and
    the envelope's top, 2.5 times it (both must bracket it)."""
    limit = CAMPAIGN.limits.gap_limit(v, mu)
    low, high = limit, SPEC.high_factor * limit
    best = _run(mu, v, high)
    assert _avoided(best.kpis), "not avoided at the top of the envelope's bracket"
    while high - low > resolution:
        mid = 0.5 * (low + high)
        result = _run(mu, v, mid)
        if _avoided(result.kpis):
            high, best = mid, result
        else:
            low = mid
    return best


def _moving(ts) -> np.ndarray:
    return ts["vx"] > 3.0  # side slip and a_y / v are not defined near standstill


@pytest.fixture(scope="module")
def dry():
    return _smallest_avoided(1.0, 25.0)


@pytest.fixture(scope="module")
def icy():
    return _smallest_avoided(0.3, 25.0)


@pytest.mark.req("LIM-006")
def test_dry_evasion_stays_on_the_road_without_sliding(dry) -> None:
    ts, k = dry.timeseries, dry.kpis
    assert k["maneuver"] == "steer"
    assert np.max(np.abs(ts["ay"])) <= 1.0 * G
    assert np.degrees(np.max(np.abs(ts["side_slip"][_moving(ts)]))) < 6.0
    assert k["road_excursion"] == 0.0 and not k["spin"]
    assert k["min_distance"] >= 0.3


@pytest.mark.req("LIM-006")
@pytest.mark.xfail(
    strict=True,
    reason="issue 15 acceptance 3 not met since the envelope counts only runs on the road: "
    "the smallest avoided one peaks at about 7.7 m/s^2 (79 % of mu*g); the runs at 8.3-8.7 "
    "m/s^2 left the road",
)
def test_dry_evasion_uses_the_friction_circle(dry) -> None:
    assert np.max(np.abs(dry.timeseries["ay"])) >= 0.85 * G


@pytest.mark.req("LIM-006")
def test_icy_evasion_does_not_spin_and_stays_on_the_road(icy) -> None:
    ts, k = icy.timeseries, icy.kpis
    assert k["maneuver"] == "steer"
    moving = _moving(ts)
    # a car that does not spin turns as fast as its path bends: r = a_y / v up to the slip rate
    yaw_error = ts["yaw_rate"][moving] - ts["ay"][moving] / ts["vx"][moving]
    assert np.max(np.abs(yaw_error)) < 0.15
    assert np.max(np.abs(ts["yaw"])) < 0.3
    assert ROAD[0] + HALF_WIDTH <= np.min(ts["y"]) and np.max(ts["y"]) <= ROAD[1] - HALF_WIDTH
    assert k["road_excursion"] == 0.0 and not k["spin"]  # the footprint, turned, too
    assert k["min_distance"] >= 0.3


@pytest.fixture(scope="module")
def fast_checks():
    from mil.whatif.last_point_check import check_envelope

    fast = [c for c in envelope.cells(SPEC) if c[1] >= 25.0]
    return check_envelope("limit", random.Random(15).sample(fast, 3))


@pytest.mark.req("LIM-007")
def test_acting_at_the_last_point_avoids_on_a_seeded_sample_of_fast_envelope_cells(
    fast_checks,
) -> None:
    from mil.whatif.branches import STEER_BRANCHES

    for c in fast_checks:
        assert not c.collision and c.trigger is not None, c  # acting that late still avoids
        # every branch was played from 0.2 s after the trigger (none collided before)
        assert [b.name for b in c.later] == ["brake", *STEER_BRANCHES], c


@pytest.mark.req("LIM-007")
@pytest.mark.xfail(
    strict=True,
    reason="issue 15 acceptance 4 not met since `steer_delay` (the limit profile stays on the "
    "road): at 25 m/s on mu 1.0 and 0.5 the plant's best steering branch still clears the car "
    "by its margin from 0.2 s after the trigger; 30 m/s on mu 0.5 is not early",
)
def test_the_last_point_is_not_early_on_a_seeded_sample_of_fast_envelope_cells(
    fast_checks,
) -> None:
    # at least 90 % of three: every one; none of the plant's branches clears by its margin
    assert all(c.not_early for c in fast_checks), [(c.mu, c.speed, c.clearing) for c in fast_checks]


@pytest.mark.req("LIM-008")
def test_campaign_run_takes_a_profile(capsys) -> None:
    from mil.cli import main
    from mil.cmd_campaign import _with_profile

    base = load_campaign("traffic")
    limit = _with_profile(base, "limit")
    assert (limit.name, limit.profile) == ("traffic-limit", "limit")
    assert limit.campaign_id.startswith("traffic-limit-")
    assert limit.campaign_id != base.campaign_id
    assert [c.profile for c in limit.cases()[:3]] == ["limit"] * 3
    assert main(["campaign", "run", "traffic", "--profile", "fast"]) == 2
    err = capsys.readouterr().err
    assert "--profile fast: unknown; known: limit, paper, r152" in err


def _row(run_id: int, gap: float, threshold: float) -> RunRow:
    avoided = gap >= threshold
    kpis = {
        "collision": not avoided,
        "min_distance": gap - threshold if avoided else 0.0,
        "road_excursion": 0.0,
        "spin": False,
    }
    return RunRow(
        "env", run_id, "s", "stationary-high", {"gap": gap}, kpis,
        "pass" if avoided else "fail", None, None, 0.0, None, "", 0.0,
    )  # fmt: skip


@pytest.mark.req("LIM-009")
def test_envelope_cell_carries_the_clearance_of_its_smallest_avoided_run() -> None:
    cell0 = envelope.results(CAMPAIGN, [])[0]
    threshold = 1.3 * cell0.gap_limit  # a stand-in controller avoids from 1.3x the limit on
    rows: dict[int, RunRow] = {}
    for _ in range(envelope.steps_per_cell(SPEC)):
        cell = envelope.replay(CAMPAIGN, 0, rows)
        if cell.finished:
            break
        rows[cell.next_step] = _row(cell.next_step, cell.next_gap, threshold)
    cell = envelope.replay(CAMPAIGN, 0, rows)
    assert cell.finished and cell.gap_min is not None
    avoided = [r for r in rows.values() if r.verdict == "pass"]
    smallest = min(avoided, key=lambda r: r.params["gap"])
    assert smallest.params["gap"] == cell.gap_min
    assert cell.clearance == pytest.approx(cell.gap_min - threshold)
    table = envelope.table(CAMPAIGN, list(rows.values()))
    first = table[f"{cell.mu:g}"][f"{cell.speed:g}"]
    assert first["clearance"] == cell.clearance
