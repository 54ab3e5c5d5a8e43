"""Dispatching cases: each goes to the executor, and its outcome comes back as a judged row.

The verdict is decided here, from the KPIs a worker returned and the sweep's criteria, so it is
the same whichever executor ran the case. Both a plain sweep (`mil.campaign.execute`) and the
envelope's bisection (`mil.campaign.envelope`) run their cases through `run_cases`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol

from mil.campaign.case import Case
from mil.campaign.outcome import Outcome
from mil.campaign.progress import Progress
from mil.campaign.spec import RECORDED_APART, Campaign
from mil.campaign.store import RunRow, Store
from mil.kpis import FORK_KPI_NAMES
from mil.provenance import code_version


class Executor(Protocol):
    workers: int

    def map(self, cases: Iterable[Case]) -> Iterator[tuple[Case, Outcome]]: ...


def judge(campaign: Campaign, case: Case, outcome: Outcome) -> tuple[dict | None, str, str | None]:
    """The KPIs kept, the verdict (pass, fail, error) and the reason of a fail."""
    if outcome.error is not None or outcome.kpis is None:
        return None, "error", None
    criteria = campaign.criteria_of(case.sweep)
    if campaign.kpis is None:
        wanted = [k for k in outcome.kpis if k not in RECORDED_APART]
    else:
        # the fork-based reference is always kept: the report judges every run against it
        forks = [k for k in FORK_KPI_NAMES if k in outcome.kpis]
        wanted = list(dict.fromkeys([*campaign.kpis, *(c.kpi for c in criteria), *forks]))
    missing = [k for k in wanted if k not in outcome.kpis]
    kpis = {k: outcome.kpis[k] for k in wanted if k in outcome.kpis}
    if missing:
        return kpis, "error", f"the run produced no KPI {', '.join(missing)}"
    failures = [f for f in (c.failure(kpis) for c in criteria) if f is not None]
    return kpis, ("fail" if failures else "pass"), "; ".join(failures) or None


def make_row(campaign: Campaign, case: Case, outcome: Outcome, fmu_hash: str | None) -> RunRow:
    kpis, verdict, reason = judge(campaign, case, outcome)
    error = outcome.error if outcome.error is not None else (reason if verdict == "error" else None)
    return RunRow(
        campaign_id=campaign.campaign_id,
        run_id=case.run_id,
        sweep=case.sweep,
        scenario=case.scenario,
        params=dict(case.params),
        kpis=kpis,
        verdict=verdict,
        reason=reason if verdict == "fail" else None,
        error=error,
        wall_time=outcome.wall_time,
        fmu_hash=fmu_hash,
        code_version=code_version(),
        finished_at=time.time(),
    )


@dataclass
class Timing:
    """Where a campaign's time went, for `mil bench`: runs' own time against the executor's."""

    runs: int = 0
    run_time: float = 0.0  # s, the runs' own wall times, summed
    dispatch_time: float = 0.0  # s, case sent to answer received, summed (includes run_time)
    commit_time: float = 0.0  # s, verdicts and database commits, summed
    elapsed: float = 0.0  # s, from first dispatch to last row committed

    @property
    def overhead_share(self) -> float:
        """The executor's time per run beyond the run itself, as a share of the run's own time."""
        overhead = self.dispatch_time - self.run_time + self.commit_time
        return overhead / self.run_time if self.run_time > 0 else float("nan")


def run_cases(
    campaign: Campaign,
    store: Store,
    executor: Executor,
    cases: list[Case],
    fmu_hash: str | None,
    progress: Progress,
    timing: Timing | None = None,
) -> list[RunRow]:
    """Run the cases, committing each row as it arrives; the rows in finishing order."""
    rows = []
    start = time.perf_counter()
    for case, outcome in executor.map(cases):
        received = time.perf_counter()
        row = make_row(campaign, case, outcome, fmu_hash)
        store.add(row)
        rows.append(row)
        progress.update(row.verdict)
        if timing is not None:
            timing.runs += 1
            timing.run_time += outcome.wall_time
            timing.dispatch_time += outcome.elapsed
            timing.commit_time += time.perf_counter() - received
    if timing is not None:
        timing.elapsed += time.perf_counter() - start
    return rows
