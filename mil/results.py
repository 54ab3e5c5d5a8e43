"""The files of one run, in its own folder.

- `kpis.json`: the KPIs without `wall_time` (which changes from run to run; it goes to
  `run.json`), so the same run gives a bit-identical file;
- `timeseries.csv`: one column per channel, every value written with its shortest exact
  representation (reading it back gives the same float64 bits);
- `channels.json`: each channel's unit and description;
- `timeseries.mf4` (with the `mdf` extra, asammdf): the same channels as ASAM MDF 4.10 with units
  and descriptions, time as the master channel;
- `scenario.toml`: the scenario as run (overrides applied, defaults written out);
- `plots/`: the figures as PNG and SVG.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from mil.errors import UserError
from mil.loop import Channel
from mil.scenario import Scenario, scenario_to_toml

VOLATILE_KPIS = ("wall_time",)
MASTER = "time"  # asammdf's name for the master (time) channel it writes


def _fmt(v: float) -> str:
    return repr(float(v))


def write_csv(path: Path, channels: tuple[Channel, ...], data: dict[str, np.ndarray]) -> None:
    names = [c.name for c in channels]
    columns = [data[n].tolist() for n in names]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        for row in zip(*columns, strict=True):
            w.writerow([_fmt(v) for v in row])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        r = csv.reader(f)
        names = next(r)
        rows = [[float(v) for v in row] for row in r]
    arr = np.asarray(rows, dtype=np.float64).reshape(len(rows), len(names))
    return {n: arr[:, i].copy() for i, n in enumerate(names)}


def mdf_available() -> bool:
    try:
        import asammdf  # noqa: F401
    except ImportError:
        return False
    return True


def write_mf4(path: Path, channels: tuple[Channel, ...], data: dict[str, np.ndarray]) -> None:
    from asammdf import MDF, Signal

    t = data["t"]
    signals = [
        Signal(
            samples=data[c.name],
            timestamps=t,
            name=c.name,
            unit=c.unit,
            comment=c.description,
        )
        for c in channels
        if c.name != "t"
    ]
    mdf = MDF(version="4.10")
    mdf.append(signals, comment="mil-bench run")
    mdf.save(path, overwrite=True)
    mdf.close()


def read_mf4(path: Path) -> dict[str, np.ndarray]:
    from asammdf import MDF

    mdf = MDF(path)
    out: dict[str, np.ndarray] = {}
    try:
        for name in mdf.channels_db:
            if name == MASTER:
                continue
            sig = mdf.get(name)
            out[name] = np.asarray(sig.samples, dtype=np.float64)
            out.setdefault("t", np.asarray(sig.timestamps, dtype=np.float64))
    finally:
        mdf.close()
    return out


def make_out_dir(path: Path, arg: str = "--out") -> Path:
    """Create the result folder `path` (and its parents), or say why it cannot be one; `arg`
    names the option it came from."""
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            what = "exists and is not a directory"
            raise UserError(f"{arg} {path}: {what}" if p == path else f"{arg} {path}: {p} {what}")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{arg} {path}: cannot create the folder: {exc.strerror or exc}") from None
    return path


def write_run(
    out_dir: Path,
    scenario: Scenario,
    kpis: dict[str, Any],
    channels: tuple[Channel, ...],
    data: dict[str, np.ndarray],
    mdf: bool | None = None,
) -> list[Path]:
    """Write the run's files (not the plots) into `out_dir`; returns the paths written."""
    make_out_dir(out_dir)
    stable = {k: v for k, v in kpis.items() if k not in VOLATILE_KPIS}
    written = []
    files = {
        "kpis.json": json.dumps(stable, indent=2, sort_keys=True) + "\n",
        "run.json": json.dumps({k: kpis[k] for k in VOLATILE_KPIS if k in kpis}, indent=2) + "\n",
        "channels.json": json.dumps(
            [{"name": c.name, "unit": c.unit, "description": c.description} for c in channels],
            indent=2,
        )
        + "\n",
        "scenario.toml": scenario_to_toml(scenario),
    }
    for name, text in files.items():
        (out_dir / name).write_text(text, encoding="utf-8")
        written.append(out_dir / name)
    write_csv(out_dir / "timeseries.csv", channels, data)
    written.append(out_dir / "timeseries.csv")
    if mdf if mdf is not None else mdf_available():
        write_mf4(out_dir / "timeseries.mf4", channels, data)
        written.append(out_dir / "timeseries.mf4")
    return written
