"""The envelope campaign: per speed and friction, the smallest visibility gap still avoided.

For each cell (mu, v) the search brackets the gap between `low_factor` and `high_factor` times
the physical limit and bisects it: probe the top (not avoided there: no envelope), probe the
bottom (avoided there: the envelope is at or below it), then halve the bracket until it is
narrower than `tolerance` times the limit. A run counts as avoided only when it passed and the
ego stayed on the road without spinning (`_avoided`). Step s of cell k is run `k * steps + s`,
and the probe of each step follows from the results of the earlier ones, so replaying the
bisection over the stored rows tells which run comes next: an interrupted envelope resumes like
any campaign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TextIO

from common.constants import G
from mil.campaign.case import Case
from mil.campaign.dispatch import Executor, Timing, run_cases
from mil.campaign.progress import Progress
from mil.campaign.spec import Campaign, EnvelopeSpec
from mil.campaign.store import RunRow, Store


def steps_per_cell(spec: EnvelopeSpec) -> int:
    return 2 + math.ceil(math.log2((spec.high_factor - spec.low_factor) / spec.tolerance))


def cells(spec: EnvelopeSpec) -> list[tuple[float, float]]:
    """(mu, speed) of each cell, in run order."""
    return [(mu, v) for mu in spec.frictions for v in spec.speeds]


@dataclass(frozen=True)
class CellResult:
    mu: float
    speed: float
    gap_limit: float
    gap_min: float | None  # smallest gap avoided; None: not avoided even at the top
    finished: bool
    next_gap: float | None  # the gap to probe next while not finished
    next_step: int
    note: str
    clearance: float | None = None  # m, the run's min_distance at gap_min


def _avoided(row: RunRow) -> bool | None:
    """Avoided: the run passed (no collision) with the ego's footprint on the road throughout
    and no spin (`mil.road_keeping`); a run without those KPIs does not count. None: an error."""
    if row.verdict == "error":
        return None
    kpis = row.kpis or {}
    on_road = kpis.get("road_excursion") == 0.0
    return row.verdict == "pass" and on_road and kpis.get("spin") is False


def replay(campaign: Campaign, index: int, rows: dict[int, RunRow]) -> CellResult:
    """The bisection of cell `index` as far as the stored rows take it."""
    spec = campaign.envelope
    assert spec is not None
    mu, speed = cells(spec)[index]
    limit = campaign.limits.gap_limit(speed, mu)
    low, high = spec.low_factor * limit, spec.high_factor * limit
    steps = steps_per_cell(spec)
    best: float | None = None
    clearance: float | None = None

    def result(finished: bool, gap: float | None, step: int, note: str) -> CellResult:
        return CellResult(mu, speed, limit, best, finished, gap, step, note, clearance)

    for step in range(steps):
        if step == 0:
            gap = high
        elif step == 1:
            gap = low
        elif high - low <= spec.tolerance * limit:
            return result(True, None, step, "bisected")
        else:
            gap = 0.5 * (low + high)
        row = rows.get(index * steps + step)
        if row is None:
            return result(False, gap, step, "running")
        avoided = _avoided(row)
        if avoided is None:
            return result(True, None, step, f"run {row.run_id} ended in an error")
        if step == 0 and not avoided:
            return result(True, None, step, "not avoided at the top of the bracket")
        if avoided:
            clearance = (row.kpis or {}).get("min_distance")
        if step == 1 and avoided:
            best = gap
            return result(True, None, step, "avoided at the bottom of the bracket")
        if avoided:
            best = high = gap
        else:
            low = gap
    return result(True, None, steps, "bisected")


def probe(campaign: Campaign, index: int, cell: CellResult) -> Case:
    """The run that probes the cell's next gap: speed, friction, visibility gap, position, time."""
    spec = campaign.envelope
    assert spec is not None and cell.next_gap is not None
    gap, v, mu = cell.next_gap, cell.speed, cell.mu
    duration = spec.approach_time + gap / v + v / (mu * G) + 2.0
    params = {
        spec.speed_path: v,
        spec.friction_path: mu,
        spec.gap_path: gap,
        spec.x_path: gap + v * spec.approach_time + spec.half_length,
        spec.duration_path: math.ceil(duration * 2.0) / 2.0,
    }
    run_id = index * steps_per_cell(spec) + cell.next_step
    return Case(
        run_id, f"mu={mu:g} v={v:g}", spec.scenario, tuple(params.items()), campaign.profile
    )


def results(campaign: Campaign, rows: list[RunRow]) -> list[CellResult]:
    by_id = {r.run_id: r for r in rows}
    assert campaign.envelope is not None
    return [replay(campaign, k, by_id) for k in range(len(cells(campaign.envelope)))]


def table(campaign: Campaign, rows: list[RunRow]) -> dict[str, dict[str, dict]]:
    """`{mu: {speed: {gap_min, gap_limit, ratio, clearance}}}` as `mil bench` reports it
    (`clearance`: the run's min_distance at gap_min)."""
    out: dict[str, dict[str, dict]] = {}
    for cell in results(campaign, rows):
        ratio = None if cell.gap_min is None else cell.gap_min / cell.gap_limit
        out.setdefault(f"{cell.mu:g}", {})[f"{cell.speed:g}"] = {
            "gap_min": cell.gap_min,
            "gap_limit": cell.gap_limit,
            "ratio": ratio,
            "clearance": cell.clearance,
        }
    return out


def run_envelope(
    campaign: Campaign,
    store: Store,
    executor: Executor,
    fmu_hash: str | None,
    stream: TextIO | None = None,
    timing: Timing | None = None,
) -> None:
    """Bisect every cell, one probe per unfinished cell per round, the rounds run in parallel."""
    spec = campaign.envelope
    assert spec is not None
    bound = len(cells(spec)) * steps_per_cell(spec)
    done = len(store.done_ids())
    counts = store.verdict_counts()
    progress = Progress(
        campaign.name, bound, done, stream, failed=counts["fail"], errors=counts["error"]
    )
    try:
        while True:
            pending = [
                (k, cell)
                for k, cell in enumerate(results(campaign, store.rows()))
                if not cell.finished
            ]
            if not pending:
                progress.total = progress.done  # the bound was the worst case
                break
            run_cases(
                campaign,
                store,
                executor,
                [probe(campaign, k, cell) for k, cell in pending],
                fmu_hash,
                progress,
                timing,
            )
    finally:
        progress.close()
