"""The campaign report: one self-contained HTML page.

Summary; outcome maps over two parameters (one panel per friction value) with the physical
limits of `mil.campaign.limits` drawn over them when the axes are ego speed and a gap; the KPI
distributions; the envelope table of an envelope campaign; per sweep, the runs worse than full
braking from their trigger (`mil.whatif.reference`), the collisions, interventions and the
evasions' clearance (`mil.campaign.against_braking`); and the failing runs with their
parameters and the command that re-runs one with plots. What each map shows is also embedded as
JSON (`<script id="outcome-maps">`) so that a reader, or a test, can check it against the data.
"""

from __future__ import annotations

import io
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from common.errors import UserError
from mil import pages
from mil.campaign import against_braking, envelope
from mil.campaign.outcome import is_number
from mil.campaign.spec import Campaign
from mil.campaign.store import RunRow, Store
from mil.kpis import KPI_UNITS
from mil.pages import Markup
from mil.whatif.reference import worse_than_braking

FRICTION = "road.friction"
# The unit of a scenario parameter, by the last part of its dotted path (format v1's keys).
PARAM_UNITS = {
    "speed": "m/s",
    "lateral_speed": "m/s",
    "noise_speed": "m/s",
    "gap": "m",
    "x": "m",
    "y": "m",
    "x_start": "m",
    "x_end": "m",
    "length": "m",
    "width": "m",
    "lane_width": "m",
    "range": "m",
    "noise_position": "m",
    "duration": "s",
    "time": "s",
    "latency": "s",
    "accel": "m/s^2",
    "heading": "rad",
    "fov": "rad",
    "friction": "1",
    "mu": "1",
    "dropout": "1",
    "steer_torque": "N m",
    "brake_pedal": "1",
    "accel_pedal": "1",
}
COLORS = {"pass": "#2a9d52", "fail": "#d1342f", "error": "#8a8a8a"}
CURVE_POINTS = 60


@dataclass(frozen=True)
class MapPanel:
    sweep: str
    x: str
    y: str
    mu: float
    points: list[dict[str, Any]]
    curves: dict[str, list[list[float]]]


def _svg(fig: Figure) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    return text[text.index("<svg") :]


def _varied(rows: list[RunRow]) -> list[str]:
    """Numeric parameters with more than one value, the most varied first."""
    values: dict[str, set] = {}
    for row in rows:
        for path, value in row.params.items():
            if is_number(value):
                values.setdefault(path, set()).add(value)
    varied = [p for p, v in values.items() if len(v) > 1 and p != FRICTION]
    return sorted(varied, key=lambda p: -len(values[p]))


def _axes(
    campaign: Campaign, rows: list[RunRow], x: str | None, y: str | None
) -> tuple[str, str] | None:
    """The map axes: the asked ones where the rows have them, else their most varied ones."""
    if campaign.envelope is not None:
        x, y = x or campaign.envelope.speed_path, y or campaign.envelope.gap_path
    x, y = x or campaign.report_x, y or campaign.report_y
    known = {p for r in rows for p in r.params}
    x, y = (x if x in known else None), (y if y in known else None)
    varied = _varied(rows)
    x = x or next((p for p in varied if p != y), None)
    y = y or next((p for p in varied if p != x), None)
    return None if x is None or y is None else (x, y)


def _check_axes(rows: list[RunRow], x: str | None, y: str | None) -> None:
    known = {p for r in rows for p in r.params}
    for flag, path in (("--x", x), ("--y", y)):
        if path is not None and path not in known:
            raise UserError(f"campaign report {flag}: no run has parameter {path!r}")


def _base_friction(scenario: str) -> float:
    """The friction of a run's base scenario (1.0 when it cannot be read, e.g. a custom runner)."""
    try:
        from mil.scenario import load_scenario

        return float(load_scenario(scenario).road.friction)
    except (UserError, ImportError, OSError, AttributeError):
        return 1.0


def _is_gap(path: str) -> bool:
    return path.split(".")[-1] == "gap"


def _limit_axes(x: str, y: str) -> str | None:
    """'xy' when x is the ego speed and y a gap, 'yx' the other way round, None otherwise."""
    if x == "ego.speed" and _is_gap(y):
        return "xy"
    if y == "ego.speed" and _is_gap(x):
        return "yx"
    return None


def outcome_maps(
    campaign: Campaign, rows: list[RunRow], x: str | None = None, y: str | None = None
) -> list[MapPanel]:
    """One panel per sweep and friction value: the runs' (x, y, verdict) and the limit curves.

    The envelope's probes make one sweep; any other sweep is mapped over `x` and `y` where it has
    them and over its own most varied parameters where it does not.
    """
    groups: dict[str, list[RunRow]] = {}
    for row in rows:
        groups.setdefault("envelope" if campaign.envelope else row.sweep, []).append(row)
    frictions: dict[str, float] = {}
    panels = []
    for sweep, members in groups.items():
        axes = _axes(campaign, members, x, y)
        if axes is None:
            continue
        sx, sy = axes
        by_mu: dict[float, list[dict[str, Any]]] = {}
        for row in members:
            if not (is_number(row.params.get(sx)) and is_number(row.params.get(sy))):
                continue
            if FRICTION in row.params:
                mu = float(row.params[FRICTION])
            else:
                mu = frictions.setdefault(row.scenario, _base_friction(row.scenario))
            point = {"run_id": row.run_id, "x": row.params[sx], "y": row.params[sy]}
            by_mu.setdefault(mu, []).append({**point, "verdict": row.verdict})
        for mu in sorted(by_mu, reverse=True):
            panels.append(
                MapPanel(sweep, sx, sy, mu, by_mu[mu], _curves(campaign, sx, sy, mu, by_mu[mu]))
            )
    return panels


def _curves(
    campaign: Campaign, x: str, y: str, mu: float, points: list[dict[str, Any]]
) -> dict[str, list[list[float]]]:
    orientation = _limit_axes(x, y)
    if orientation is None:
        return {}
    speeds = [p["x" if orientation == "xy" else "y"] for p in points]
    grid = np.linspace(0.0, max(speeds) * 1.05, CURVE_POINTS)
    curves = {}
    for name, fn in (("brake", campaign.limits.brake_gap), ("steer", campaign.limits.steer_gap)):
        pairs = [[float(v), fn(float(v), mu)] for v in grid]
        curves[name] = pairs if orientation == "xy" else [[g, v] for v, g in pairs]
    return curves


def axis_label(path: str) -> str:
    """A parameter path with its unit, `ego.speed [m/s]` (the path alone when unknown)."""
    unit = PARAM_UNITS.get(path.split(".")[-1])
    return f"{path} [{unit}]" if unit else path


def kpi_label(name: str) -> str:
    """A KPI name with its unit, `final_gap [m]` (the name alone for a count or a label)."""
    unit = KPI_UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def _map_figure(panel: MapPanel, envelope_points: list[tuple[float, float]]) -> str:
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    for verdict, color in COLORS.items():
        pts = [p for p in panel.points if p["verdict"] == verdict]
        if pts:
            sc = ax.scatter(
                [p["x"] for p in pts],
                [p["y"] for p in pts],
                s=22,
                c=color,
                label=f"{verdict} ({len(pts)})",
                edgecolors="none",
            )
            sc.set_gid(f"points-{verdict}")
    styles = {
        "brake": ("#1f4e9c", "last point to brake"),
        "steer": ("#b5651d", "last point to steer"),
    }
    for name, pairs in panel.curves.items():
        color, label = styles[name]
        (line,) = ax.plot(
            [p[0] for p in pairs], [p[1] for p in pairs], color=color, lw=1.6, label=label
        )
        line.set_gid(f"limit-{name}")
    if envelope_points:
        ax.plot(
            *zip(*envelope_points, strict=True), "k^-", ms=5, lw=1, label="smallest gap avoided"
        )
    if panel.curves:
        top = max(p["y"] for p in panel.points) * 1.15
        ax.set_ylim(0.0, top) if _limit_axes(panel.x, panel.y) == "xy" else ax.set_xlim(0.0, top)
    ax.set_xlabel(axis_label(panel.x))
    ax.set_ylabel(axis_label(panel.y))
    ax.set_title(f"{panel.sweep}, mu = {panel.mu:g}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _svg(fig)


def _distribution(name: str, rows: list[RunRow]) -> str | None:
    values = [(r.kpis or {}).get(name) for r in rows if r.kpis and name in r.kpis]
    if not values:
        return None
    fig = Figure(figsize=(3.6, 2.6), layout="constrained")
    ax = fig.add_subplot()
    if all(is_number(v) for v in values):
        ax.hist([float(v) for v in values], bins=min(30, max(5, len(values) // 4)), color="#4c72b0")
    elif all(isinstance(v, bool | str) or v is None for v in values):
        counts = Counter(str(v).lower() if isinstance(v, bool) or v is None else v for v in values)
        ax.bar(list(counts), list(counts.values()), color="#4c72b0")
    else:
        return None
    ax.set_title(name, fontsize=10)
    ax.set_xlabel(kpi_label(name), fontsize=8)
    ax.set_ylabel("runs", fontsize=8)
    ax.tick_params(labelsize=7)
    return _svg(fig)


def _summary(
    campaign: Campaign, rows: list[RunRow], db: Path, store_provenance: list[dict] | None = None
) -> list[tuple[str, Any]]:
    counts = Counter(r.verdict for r in rows)
    total = None if campaign.envelope is not None else len(campaign.cases())
    items = [
        ("campaign", campaign.campaign_id),
        ("description", campaign.description),
        ("file", campaign.file),
        ("database", db),
        ("profile", campaign.profile),
        ("runs", f"{len(rows)}" + ("" if total is None else f" of {total}")),
        ("pass / fail / error", f"{counts['pass']} / {counts['fail']} / {counts['error']}"),
        ("worse than braking", sum(worse_than_braking(r.kpis or {}) for r in rows)),
        ("run time (sum)", f"{sum(r.wall_time for r in rows):.1f} s"),
        ("FMU", ", ".join(sorted({str(r.fmu_hash)[:16] for r in rows}))),
        ("code version", ", ".join(sorted({r.code_version for r in rows}))),
        ("limits", ", ".join(f"{k} = {v:g}" for k, v in campaign.limits.__dict__.items())),
    ]
    last = (store_provenance or [None])[-1]
    if last is not None:
        command = " ".join(last.get("command") or [])
        items.append(("last run by", f"{command} ({last.get('created')}, {last.get('platform')})"))
    return items


def _failures(rows: list[RunRow]) -> list[dict[str, Any]]:
    """The runs that did not pass, with their parameters and why."""
    return [
        {
            "row": r,
            "params": ", ".join(f"{k} = {v!r}" for k, v in r.params.items()),
            "why": r.reason if r.verdict == "fail" else (r.error or "").splitlines()[0],
        }
        for r in rows
        if r.verdict != "pass"
    ]


def _against_braking(rows: list[RunRow]) -> dict[str, Any]:
    """Per sweep the outcome against braking and the evasions' clearance; the runs worse."""
    worse = []
    for r in rows:
        kpis = r.kpis or {}
        if worse_than_braking(kpis):
            ref = kpis["ref_brake"]
            hit = f"hits at {ref['impact_speed']:.2f} m/s" if ref["collision"] else "avoids"
            worse.append(
                {
                    "row": r,
                    "impact_speed": kpis["impact_speed"],
                    "reference": hit,
                    "at": ref["at"],
                    "basis": ref["basis"],
                }
            )
    table = against_braking.per_sweep((r.sweep, r.kpis or {}) for r in rows)
    return {
        "any_reference": any(o.with_reference for o in table),
        "per_sweep": table,
        "clearance_aim": against_braking.CLEARANCE_AIM,
        "worse": worse,
    }


def render(store: Store, x: str | None = None, y: str | None = None) -> str:
    campaign, rows = store.campaign(), store.rows()
    if not rows:
        raise UserError(f"{store.path}: the campaign has no finished runs yet")
    _check_axes(rows, x, y)
    panels = outcome_maps(campaign, rows, x, y)
    cells = envelope.results(campaign, rows) if campaign.envelope is not None else []
    maps = [
        Markup(_map_figure(p, [(c.speed, c.gap_min) for c in cells if c.mu == p.mu and c.gap_min]))
        for p in panels
    ]
    kpis = sorted({k for r in rows for k in (r.kpis or {})})
    dists = [Markup(d) for d in (_distribution(k, rows) for k in kpis) if d]
    data = json.dumps([p.__dict__ for p in panels]).replace("</", "<\\/")
    return pages.render(
        "campaign.html.j2",
        title=f"Campaign {campaign.name}",
        summary=_summary(campaign, rows, store.path, store.provenance()),
        curves=any(p.curves for p in panels),
        maps=maps,
        envelope=cells if campaign.envelope is not None else None,
        dists=dists,
        braking=_against_braking(rows),
        failures=_failures(rows),
        db=store.path,
        maps_json=Markup(data),
    )


def write_report(store: Store, out: Path, x: str | None = None, y: str | None = None) -> None:
    """Render the report and write it to `out` (`mil campaign report` checks the path first)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(store, x, y), encoding="utf-8")
