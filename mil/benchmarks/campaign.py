"""`mil bench` section `campaign`: throughput of the `paper` campaign on the local executor.

`runs_per_min` counts the campaign's runs over its wall time from the first dispatch to the last
commit (worker start included) on one worker per core. `overhead_share` is the executor's time
per run beyond the run's own time (sending the case, receiving the answer, the verdict and the
database commit) against the run's own time; target < 5 %. The one-off worker start-up is
reported apart (`startup_s`), as is `utilisation`, the share of the workers' wall time spent in
runs, which also counts the start-up and the last runs' tail.
"""

from __future__ import annotations

import io
import os
import tempfile
import time
from pathlib import Path

CAMPAIGN = "paper"


def run() -> dict:
    from mil.campaign.execute import Timing, run_campaign
    from mil.campaign.executors import LocalExecutor
    from mil.campaign.spec import load_campaign
    from mil.campaign.store import Store
    from mil.cmd_campaign import check_cases, make_job

    campaign = load_campaign(CAMPAIGN)
    job = make_job(campaign)
    check_cases(campaign, job)
    timing = Timing()
    workers = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp) / "bench.sqlite")
        start = time.perf_counter()
        with LocalExecutor(job, workers=workers, time_limit=campaign.time_limit) as executor:
            summary = run_campaign(campaign, store, executor, job.fmu_hash, io.StringIO(), timing)
            startup = executor.startup_time
        wall = time.perf_counter() - start
        store.close()
    return {
        "runs_per_min": 60.0 * timing.runs / timing.elapsed,
        "overhead_share": timing.overhead_share,
        "runs": timing.runs,
        "workers": workers,
        "wall_s": wall,
        "startup_s": startup,
        "mean_run_s": timing.run_time / timing.runs,
        "utilisation": timing.run_time / (timing.elapsed * workers),
        "errors": summary["error"],
        "failed": summary["fail"],
    }
