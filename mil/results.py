"""The files of one run, in its own folder.

- `kpis.json`: the KPIs without `wall_time` (which changes from run to run; it goes to
  `run.json`), so the same run gives a bit-identical file;
- `timeseries.csv`: one column per channel, every value written with its shortest exact
  representation (reading it back gives the same float64 bits);
- `channels.json`: each channel's unit and description (the CSV's header carries names only);
- `timeseries.mf4` (with the `mdf` extra, asammdf): the same channels as ASAM MDF 4.10 with units
  and descriptions, time as the master channel, and the `mode` channel with a value-to-text
  conversion (0 normal, 1 warning, ...) so that MDF viewers show the mode's name;
- `run.json`: the provenance record (`mil.provenance`) and the wall time;
- `scenario.toml`: the scenario as run (overrides applied, defaults written out);
- `plots/`: the figures as PNG and SVG.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mil.loop import MODE_CODES, Channel
from mil.outputs import clear_previous, out_dir
from mil.scenario import Scenario, scenario_to_toml

VOLATILE_KPIS = ("wall_time",)
MASTER = "time"  # asammdf's name for the master (time) channel it writes
PLOT_STEMS = ("topview", "longitudinal", "tracking")
# Everything a run writes into its folder: removed first when a folder is reused.
RUN_FILES = (
    "kpis.json",
    "run.json",
    "channels.json",
    "scenario.toml",
    "timeseries.csv",
    "timeseries.mf4",
    *(f"plots/{stem}.{ext}" for stem in PLOT_STEMS for ext in ("png", "svg")),
)


def mode_conversion() -> dict[str, object]:
    """The MDF4 value-to-text conversion of the `mode` channel (asammdf's dict form)."""
    conv: dict[str, object] = {}
    for i, (mode, code) in enumerate(sorted(MODE_CODES.items(), key=lambda kv: kv[1])):
        conv[f"val_{i}"] = code
        conv[f"text_{i}"] = mode.value.encode()
    conv["default"] = b"unknown"
    return conv


def write_csv(path: Path, channels: tuple[Channel, ...], data: dict[str, np.ndarray]) -> None:
    """Every channel as a column; each value as `repr` of its Python float (the shortest text
    that reads back to the same double), which is what the csv module writes for a float."""
    names = [c.name for c in channels]
    columns = [np.asarray(data[n], dtype=np.float64).tolist() for n in names]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        w.writerows(zip(*columns, strict=True))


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
            conversion=mode_conversion() if c.name == "mode" else None,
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
            sig = mdf.get(name, raw=True)
            out[name] = np.asarray(sig.samples, dtype=np.float64)
            out.setdefault("t", np.asarray(sig.timestamps, dtype=np.float64))
    finally:
        mdf.close()
    return out


def make_out_dir(path: Path, arg: str = "--out") -> Path:
    """Create the result folder `path` (and its parents) after checking that it can be written,
    or say why it cannot be one; `arg` names the option it came from (see `mil.outputs`)."""
    return out_dir(path, arg)


def write_run(
    out_dir: Path,
    scenario: Scenario,
    kpis: dict[str, Any],
    channels: tuple[Channel, ...],
    data: dict[str, np.ndarray],
    mdf: bool | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> list[Path]:
    """Write the run's files (not the plots) into `out_dir`, after removing what an earlier run
    left there; `provenance` (`mil.provenance.record`) goes to `run.json` with the wall time.
    Returns the paths written."""
    make_out_dir(out_dir)
    clear_previous(out_dir, RUN_FILES)
    stable = {k: v for k, v in kpis.items() if k not in VOLATILE_KPIS}
    volatile = {k: kpis[k] for k in VOLATILE_KPIS if k in kpis}
    written = []
    files = {
        "kpis.json": json.dumps(stable, indent=2, sort_keys=True) + "\n",
        "run.json": json.dumps({**(provenance or {}), **volatile}, indent=2, sort_keys=True) + "\n",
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
