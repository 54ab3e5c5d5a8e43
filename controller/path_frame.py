"""Path-error coordinates: where the ego stands relative to a Plan (arc length, errors, curvature).

The plan is a polyline in the road frame; it is extended straight beyond both ends along its end
headings so that a car that has finished the manoeuvre keeps tracking the final line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.types import Plan

_EXTENSION = 1.0e4  # m, length of the straight extensions beyond the plan's ends


@dataclass(frozen=True)
class PathPoint:
    """The ego's projection onto the path."""

    s: float  # arc length along the (extended) path, m
    lateral_error: float  # CG minus path, normal to the path, left positive, m
    heading: float  # path heading at the projection, rad
    curvature: float  # path curvature at the projection, 1/m


class PathFrame:
    """Projects points onto one Plan's path and looks up its curvature along the arc length."""

    def __init__(self, plan: Plan) -> None:
        x = np.asarray(plan.x, dtype=float)
        y = np.asarray(plan.y, dtype=float)
        heading = np.asarray(plan.heading, dtype=float)
        curvature = np.asarray(plan.curvature, dtype=float)
        n = x.size
        if n < 2 or not (y.size == heading.size == curvature.size == n):
            raise ValueError(
                f"Plan: x, y, heading and curvature need the same length >= 2, got "
                f"{x.size}, {y.size}, {heading.size}, {curvature.size}"
            )
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(heading))):
            raise ValueError("Plan: x, y and heading must be finite")
        if not np.all(np.isfinite(curvature)):
            raise ValueError("Plan: curvature must be finite")
        h0, h1 = heading[0], heading[-1]
        self._x = np.concatenate(
            ([x[0] - _EXTENSION * np.cos(h0)], x, [x[-1] + _EXTENSION * np.cos(h1)])
        )
        self._y = np.concatenate(
            ([y[0] - _EXTENSION * np.sin(h0)], y, [y[-1] + _EXTENSION * np.sin(h1)])
        )
        self._heading = np.unwrap(np.concatenate(([h0], heading, [h1])))
        self._curvature = np.concatenate(([0.0], curvature, [0.0]))
        self._dx = np.diff(self._x)
        self._dy = np.diff(self._y)
        seg_len2 = self._dx**2 + self._dy**2
        if np.any(seg_len2 <= 0.0):
            raise ValueError("Plan: consecutive samples must not coincide")
        self._seg_len2 = seg_len2
        self._s = np.concatenate(([0.0], np.cumsum(np.sqrt(seg_len2)))) - _EXTENSION
        # the extension segments get no curvature ramp: the end values hold up to the plan's ends
        self._s_curv = self._s.copy()
        self._s_curv[0] = self._s[1] - 1e-9
        self._s_curv[-1] = self._s[-2] + 1e-9

    def project(self, x: float, y: float) -> PathPoint:
        """The nearest point of the path to (x, y)."""
        px = x - self._x[:-1]
        py = y - self._y[:-1]
        t = np.clip((px * self._dx + py * self._dy) / self._seg_len2, 0.0, 1.0)
        ex = px - t * self._dx
        ey = py - t * self._dy
        i = int(np.argmin(ex * ex + ey * ey))
        ti = float(t[i])
        seg_len = float(np.sqrt(self._seg_len2[i]))
        cross = (self._dx[i] * py[i] - self._dy[i] * px[i]) / seg_len
        s = float(self._s[i] + ti * seg_len)
        heading = float(self._heading[i] + ti * (self._heading[i + 1] - self._heading[i]))
        return PathPoint(
            s=s, lateral_error=float(cross), heading=heading, curvature=self.curvature(s)
        )

    def curvature(self, s: float | np.ndarray) -> float | np.ndarray:
        """Path curvature at arc length(s) s; zero beyond the plan's ends."""
        value = np.interp(s, self._s_curv, self._curvature, left=0.0, right=0.0)
        return float(value) if np.ndim(value) == 0 else value
