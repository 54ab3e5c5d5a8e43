"""The what-if top view: every branch's driven path and ego footprints from the fork on, the
other road users as they moved in each branch, and where a branch collided."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.patches import Polygon

from mil.collision import corners
from mil.plots import ACTOR, STYLE, _every, _save, plt
from mil.whatif.session import WhatIf

COLOURS = {
    "none": "#7f7f7f",
    "brake": "#d62728",
    "steer_left": "#1f77b4",
    "steer_right": "#17becf",
    "brake_steer_left": "#9467bd",
    "brake_steer_right": "#e377c2",
    "controller": "#2ca02c",
}


def topview(w: WhatIf, out: Path) -> list[Path]:
    road, g, k0 = w.scenario.road, w.geometry, w.fork.k
    off = g.cg_to_front - 0.5 * g.length
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(11, 4.2))
        ax.axhspan(road.y_right, road.y_left, color="#f0f0f0", zorder=0)
        lines = road.lane_lines()
        for i, y in enumerate(lines):
            edge = i in (0, len(lines) - 1)
            ax.axhline(y, color="k" if edge else "#7f7f7f", lw=1.0, ls="-" if edge else "--")
        x_lo, x_hi = math.inf, -math.inf
        for o in w.branches:
            d = o.recording.data
            colour = COLOURS[o.name]
            ax.plot(d["x"][: k0 + 1], d["y"][: k0 + 1], color="k", lw=1.0, zorder=3)
            label = f"{o.name}: " + (f"hit at {o.impact_speed:.1f} m/s" if o.collision else "clear")
            ax.plot(d["x"][k0:], d["y"][k0:], color=colour, lw=1.4, zorder=4, label=label)
            t = d["t"][k0:]
            for i in k0 + _every(t):
                c, s = math.cos(d["yaw"][i]), math.sin(d["yaw"][i])
                pts = corners(
                    d["x"][i] + off * c, d["y"][i] + off * s, d["yaw"][i], g.length, g.width
                )
                ax.add_patch(Polygon(pts, closed=True, fill=False, ec=colour, lw=0.8, zorder=4))
                for a in w.scenario.actors:
                    ap = corners(
                        d[f"{a.name}.x"][i],
                        d[f"{a.name}.y"][i],
                        d[f"{a.name}.heading"][i],
                        a.length,
                        a.width,
                    )
                    ax.add_patch(Polygon(ap, closed=True, fc=ACTOR, alpha=0.08, ec=colour, lw=0.5))
            if o.collision:
                ax.plot(d["x"][-1], d["y"][-1], "x", color=colour, ms=9, mew=2, zorder=6)
            x_lo = min(x_lo, float(np.min(d["x"][k0:])) - g.length)
            x_hi = max(x_hi, float(np.max(d["x"][k0:])) + g.length)
            for a in w.scenario.actors:
                x_hi = max(x_hi, float(np.max(d[f"{a.name}.x"][k0:])) + a.length)
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(road.y_right - 1.5, road.y_left + 1.5)
        ax.set_xlabel("road x [m]")
        ax.set_ylabel("road y [m]")
        ax.set_title(
            f"{w.scenario.name}: what-if branches from t = {w.fork.t:.2f} s ({w.basis}); "
            f"best {w.best.name}"
        )
        ax.legend(loc="upper left", fontsize=7, ncol=2, framealpha=0.9)
        return _save(fig, out, "whatif_topview")
