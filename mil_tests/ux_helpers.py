"""Shared bits of the UX tests: a folder nobody can write into, a tiny numeric campaign, and a
`mil` subprocess with the worktree and the test helpers on its path."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent

# 60 closed-form runs (campaign_numeric.kpis): the slow ones at short gaps collide and fail.
NUMERIC = """
name = "numeric"
runner = "campaign_numeric:{fn}"
criteria = {{ collision = false }}
[[sweep]]
name = "grid"
scenario = "stationary-high"
[sweep.grid]
"ego.speed" = {{ start = 10.0, stop = 29.0, step = 1.0 }}
gap = [25.0, 45.0, 65.0]
"""


def numeric_campaign(folder: Path, fn: str = "kpis") -> Path:
    path = folder / "numeric.toml"
    path.write_text(NUMERIC.format(fn=fn), encoding="utf-8")
    return path


def unwritable_dir(tmp_path: Path) -> Path:
    """An existing folder this process cannot create files in (root ignores modes: /sys)."""
    if os.geteuid() == 0:
        return Path("/sys")
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    return folder


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(TESTS)])}


def mil(*args: str) -> list[str]:
    return [sys.executable, "-m", "mil.cli", *args]


def structured(case: object) -> dict[str, object]:
    """A run function whose KPIs hold tables, as the scenario loop's do: an intervention with
    its time, mode and gap (None on the fast runs), and the peak thresholds."""
    speed = float(case.overrides["ego.speed"])  # type: ignore[attr-defined]
    first = None if speed > 20.0 else {"t": speed / 10.0, "mode": "brake", "gap": 2.0 * speed}
    return {
        "collision": False,
        "first_intervention": first,
        "thresholds_peak": {"L_w": 3.0 * speed, "L_b": 2.0 * speed, "L_s": None},
    }
