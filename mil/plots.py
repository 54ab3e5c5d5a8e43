"""The figures engineers look at after a run, PNG and SVG, in one consistent look.

- `topview`: road, footprints over time (ego and actors, every 0.5 s, each named in the
  legend), scenery, markers where warning, braking and steering began, the corridor and path of
  the first evasive plan (none on a run that never steered), later replans (thin) and the driven
  path (Figs. 13, 17, 21); time labels stay inside the axes;
- `longitudinal`: speed, deceleration, the mode timeline and the gap against L_w, L_b, L_s
  (paper Figs. 15, 19);
- `tracking`: lateral and heading error, steering-wheel angle, lateral acceleration
  (paper Figs. 14, 18, 22).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from controller.types import Mode, Plan  # noqa: E402
from mil.collision import corners  # noqa: E402
from mil.loop import MODE_CODES, EgoGeometry, Recording  # noqa: E402
from mil.scenario import Scenario  # noqa: E402

EGO = "#1f77b4"
ACTOR = "#d62728"
PLAN = "#2ca02c"
CORRIDOR = "#98df8a"
GREY = "#7f7f7f"
STYLE = {
    "figure.dpi": 100,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "svg.hashsalt": "mil-bench",
}
FOOTPRINT_EVERY = 0.5  # s
LABEL_EVERY = 4  # footprints between time labels
MAX_REPLANS = 12  # replanned paths drawn, thinned evenly


def _save(fig: plt.Figure, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    fig.savefig(paths[0], dpi=120, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight", metadata={"Date": None})
    plt.close(fig)
    return paths


def _every(t: np.ndarray) -> np.ndarray:
    step = max(1, round(FOOTPRINT_EVERY / (t[1] - t[0]))) if t.size > 1 else 1
    idx = np.arange(0, t.size, step)
    return idx if idx[-1] == t.size - 1 else np.append(idx, t.size - 1)


# Where each kind of intervention began: (label, modes, marker, colour).
ONSETS = (
    ("warning", (Mode.WARNING,), "o", "#ff7f0e"),
    ("braking", (Mode.BRAKE, Mode.FULL_BRAKE, Mode.PRECRASH), "s", "#d62728"),
    ("steering", (Mode.STEER,), "^", PLAN),
)


def _first_evasion(rec: Recording) -> Plan | None:
    """The first evasive plan; None on a run that never planned an evasion (a lane-keeping
    reference has no corridor worth drawing)."""
    for _, plan in rec.plans:
        if plan.side != 0:
            return plan
    return None


def onsets(rec: Recording) -> list[tuple[str, int]]:
    """(label, sample index) of the first sample of each kind of intervention the run had."""
    found = []
    for label, modes, _, _ in ONSETS:
        codes = [MODE_CODES[m] for m in modes]
        idx = np.flatnonzero(np.isin(rec.data["mode"], codes))
        if idx.size:
            found.append((label, int(idx[0])))
    return found


def _y_limits(scenario: Scenario, rec: Recording) -> tuple[float, float]:
    """The road with 1 m either side, widened (by at most 8 m) to the scenery and the actors."""
    road, d = scenario.road, rec.data
    y_lo, y_hi = road.y_right - 1.0, road.y_left + 1.0
    spans = [(s.y - 0.5 * s.width, s.y + 0.5 * s.width) for s in scenario.scenery]
    for a in scenario.actors:
        ys = d[f"{a.name}.y"]
        spans.append((float(np.min(ys)) - 0.5 * a.width, float(np.max(ys)) + 0.5 * a.width))
    for lo, hi in spans:
        y_lo = max(min(y_lo, lo - 0.5), road.y_right - 8.0)
        y_hi = min(max(y_hi, hi + 0.5), road.y_left + 8.0)
    return y_lo, y_hi


def topview(scenario: Scenario, rec: Recording, geometry: EgoGeometry, out: Path) -> list[Path]:
    with plt.rc_context(STYLE):
        return _save(topview_figure(scenario, rec, geometry), out, "topview")


def topview_figure(scenario: Scenario, rec: Recording, geometry: EgoGeometry) -> plt.Figure:
    """The top view as a figure (for `topview`, and for tests to look at its artists)."""
    d = rec.data
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(11, 3.6))
        road = scenario.road
        y_lo, y_hi = _y_limits(scenario, rec)
        y_mid = 0.5 * (y_lo + y_hi)
        x_lo = min(float(np.min(d["x"])) - geometry.length, 0.0)
        x_hi = float(np.max(d["x_front"])) + 10.0
        for a in scenario.actors:
            x_hi = max(x_hi, float(np.max(d[f"{a.name}.x"])) + a.length)
        x_hi = min(x_hi, float(np.max(d["x_front"])) + 60.0)
        ax.axhspan(road.y_right, road.y_left, color="#f0f0f0", zorder=0)
        lines = road.lane_lines()
        for i, y in enumerate(lines):
            edge = i in (0, len(lines) - 1)
            ax.axhline(
                y,
                color="k" if edge else GREY,
                lw=1.2 if edge else 0.8,
                ls="-" if edge else "--",
                zorder=1,
            )
        for s in scenario.scenery:
            ax.add_patch(
                Polygon(
                    corners(s.x, s.y, s.heading, s.length, s.width),
                    closed=True,
                    fc="#c7b299",
                    ec="#8c6d46",
                    zorder=1,
                    label=s.name or None,
                )
            )
        plan = _first_evasion(rec)
        if plan is not None:
            ax.fill_between(
                plan.x,
                plan.corridor_min,
                plan.corridor_max,
                color=CORRIDOR,
                alpha=0.35,
                zorder=2,
                label="corridor",
            )
            ax.plot(plan.x, plan.y, color=PLAN, lw=1.6, ls="--", zorder=4, label="first plan")
            replans = [p for _, p in rec.plans if p.side != 0 and p is not plan]
            for i, p in enumerate(replans[:: max(1, len(replans) // MAX_REPLANS)]):
                label = "replans" if i == 0 else None
                ax.plot(p.x, p.y, color=PLAN, lw=0.6, alpha=0.35, zorder=3, label=label)
        ax.plot(d["x"], d["y"], color=EGO, lw=1.4, zorder=4, label="driven path (CG)")
        off = geometry.cg_to_front - 0.5 * geometry.length
        idx = _every(d["t"])
        for j, i in enumerate(idx):
            c, s = math.cos(d["yaw"][i]), math.sin(d["yaw"][i])
            pts = corners(
                d["x"][i] + off * c,
                d["y"][i] + off * s,
                d["yaw"][i],
                geometry.length,
                geometry.width,
            )
            ax.add_patch(
                Polygon(
                    pts,
                    closed=True,
                    fill=False,
                    ec=EGO,
                    lw=0.7,
                    alpha=0.25 + 0.75 * j / max(1, len(idx) - 1),
                    zorder=3,
                    label=f"ego ({scenario.ego.vehicle})" if j == len(idx) - 1 else None,
                )
            )
            label_it = j % LABEL_EVERY == 0
            if label_it:
                ax.annotate(
                    f"{d['t'][i]:g} s",
                    (d["x_front"][i], d["y"][i]),
                    fontsize=6,
                    color=EGO,
                    xytext=(0, -9 if d["y"][i] > y_lo + 1.0 else 5),
                    textcoords="offset points",
                    ha="right",
                    annotation_clip=True,
                    clip_on=True,
                )
            for a in scenario.actors:
                n = a.name
                pts = corners(
                    d[f"{n}.x"][i], d[f"{n}.y"][i], d[f"{n}.heading"][i], a.length, a.width
                )
                if label_it:
                    ay = d[f"{n}.y"][i]
                    ax.annotate(
                        f"{d['t'][i]:g} s",
                        (d[f"{n}.x"][i], ay),
                        fontsize=6,
                        color=ACTOR,
                        xytext=(0, 7 if ay < y_mid else -7),
                        textcoords="offset points",
                        ha="center",
                        va="bottom" if ay < y_mid else "top",
                        annotation_clip=True,
                        clip_on=True,
                    )
                seen = d[f"{n}.revealed"][i] > 0.5
                ax.add_patch(
                    Polygon(
                        pts,
                        closed=True,
                        fill=seen,
                        fc=ACTOR,
                        ec=ACTOR,
                        lw=0.7,
                        alpha=0.15 + 0.5 * j / max(1, len(idx) - 1),
                        zorder=3,
                        label=f"{n} ({a.type})" if j == len(idx) - 1 else None,
                    )
                )
        if rec.contact is not None:
            i = int(np.searchsorted(d["t"], rec.contact.t))
            ax.plot(
                d["x_front"][min(i, d["t"].size - 1)],
                d["y"][min(i, d["t"].size - 1)],
                "kx",
                ms=10,
                mew=2,
                zorder=5,
                label="contact",
            )
        for label, i in onsets(rec):
            _, _, marker, colour = next(o for o in ONSETS if o[0] == label)
            ax.plot(
                d["x_front"][i],
                d["y"][i],
                marker,
                color=colour,
                mec="k",
                ms=7,
                zorder=6,
                label=f"{label} began (t = {d['t'][i]:.2f} s)",
                gid=f"onset-{label}",
            )
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(y_lo, y_hi)
        ax.set_xlabel("x along the road [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{scenario.name}: top view (footprints every {FOOTPRINT_EVERY:g} s; "
            "filled actor: seen by the sensor)"
        )
        ax.legend(loc="upper left", fontsize=7, ncols=4, bbox_to_anchor=(0.0, -0.22))
        return fig


def longitudinal(scenario: Scenario, rec: Recording, out: Path) -> list[Path]:
    d = rec.data
    t = d["t"]
    primary = scenario.primary_actor
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
        axs[0].plot(t, np.hypot(d["vx"], d["vy"]), color=EGO, label="ego")
        if primary is not None:
            axs[0].plot(t, d[f"{primary.name}.speed"], color=ACTOR, label=primary.name)
        axs[0].set_ylabel("speed [m/s]")
        axs[1].plot(t, -d["ax"], color=EGO, label="ego deceleration (-ax)")
        axs[1].plot(t, d["brake_decel"], color=GREY, ls="--", label="brake demand")
        axs[1].plot(t, -d["a_target"], color=PLAN, ls=":", label="target (-a_target)")
        axs[1].set_ylabel("deceleration [m/s^2]")
        axs[2].step(t, d["mode"], where="post", color="k")
        axs[2].set_yticks(list(MODE_CODES.values()), [m.value for m in MODE_CODES])
        axs[2].set_ylim(-0.5, len(Mode) - 0.5)
        axs[2].set_ylabel("mode")
        gap = d["gap"]
        if primary is not None:
            axs[3].plot(t, d[f"{primary.name}.gap"], color=GREY, lw=0.8, label="true gap")
        axs[3].plot(t, gap, color="k", label="gap (controller)")
        for key, color in (("L_w", "#ff7f0e"), ("L_b", "#d62728"), ("L_s", "#9467bd")):
            axs[3].plot(t, d[key], color=color, ls="--", label=key)
        top = np.nanmax(np.concatenate([gap, d["L_w"], [10.0]]))
        axs[3].set_ylim(0.0, min(float(top) * 1.1, 200.0))
        axs[3].set_ylabel("distance [m]")
        axs[3].set_xlabel("t [s]")
        for a in axs:
            if a is not axs[2]:
                a.legend(fontsize=7, loc="best")
        fig.suptitle(f"{scenario.name}: longitudinal")
        return _save(fig, out, "longitudinal")


def tracking(scenario: Scenario, rec: Recording, out: Path) -> list[Path]:
    d = rec.data
    t = d["t"]
    steer = d["mode"] == MODE_CODES[Mode.STEER]
    with plt.rc_context(STYLE):
        fig, axs = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
        panels = (
            ("lateral_error", "lateral error [m]"),
            ("heading_error", "heading error [rad]"),
            ("steering_wheel_angle", "steering-wheel angle [rad]"),
            ("ay", "lateral acceleration [m/s^2]"),
        )
        for a, (key, label) in zip(axs, panels, strict=True):
            a.plot(t, d[key], color=EGO)
            if steer.any():
                a.fill_between(
                    t,
                    0,
                    1,
                    where=steer,
                    transform=a.get_xaxis_transform(),
                    color=CORRIDOR,
                    alpha=0.3,
                    label="steering",
                )
            a.set_ylabel(label)
        axs[2].plot(t, d["cmd_steering_wheel_angle"], color=GREY, ls="--", label="command")
        axs[2].legend(fontsize=7, loc="best")
        axs[3].set_xlabel("t [s]")
        fig.suptitle(f"{scenario.name}: path tracking")
        return _save(fig, out, "tracking")


def plot_run(scenario: Scenario, rec: Recording, geometry: EgoGeometry, out: Path) -> list[Path]:
    """All figures of one run into `out`."""
    return [
        *topview(scenario, rec, geometry, out),
        *longitudinal(scenario, rec, out),
        *tracking(scenario, rec, out),
    ]
