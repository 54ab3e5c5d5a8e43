"""`mil bench` section `envelope`: per mu and speed, the smallest avoided visibility gap of a
stationary obstacle (bisection, built-in campaign `envelope`), the physical limit and the ratio.

`{mu: {speed: {gap_min, gap_limit, ratio}}}`; `gap_min` and `ratio` are null where the
controller did not avoid the obstacle even at the top of the search bracket.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

CAMPAIGN = "envelope"


def run() -> dict:
    from mil.campaign import envelope
    from mil.campaign.execute import run_campaign
    from mil.campaign.executors import LocalExecutor
    from mil.campaign.spec import load_campaign
    from mil.campaign.store import Store
    from mil.cmd_campaign import check_cases, make_job

    campaign = load_campaign(CAMPAIGN)
    job = make_job(campaign)
    check_cases(campaign, job)
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp) / "envelope.sqlite")
        workers = os.cpu_count() or 1
        with LocalExecutor(job, workers=workers, time_limit=campaign.time_limit) as executor:
            run_campaign(campaign, store, executor, job.fmu_hash, io.StringIO())
        rows = store.rows()
        store.close()
    return envelope.table(campaign, rows)
