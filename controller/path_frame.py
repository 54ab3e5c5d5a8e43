"""Path-error coordinates: where the ego stands relative to a Plan (arc length, errors, curvature).

A Plan is sampled in time, often coarsely (the planner's 0.1 s); a coarse one is resampled
through a cubic spline of (x, y)(t) to pieces of at most `MAX_PIECE` metres and the direction
(tangent) and curvature of the centre of gravity's path come from the spline's derivatives,
smooth across the plan's samples; a fine one is used as it is, with derivatives by differences.
The spline is scipy's `CubicSpline` (not-a-knot), its slopes solved (LAPACK's tridiagonal
`gtsv`, as scipy does) and its pieces evaluated here directly with the same arithmetic: a new
plan arrives with every replan, and the general classes cost twice as much.
The heading error is the yaw minus this direction, the
standard path-tracking error that goes with a lateral error of the centre of gravity. The plan's
`heading` field is not used: the planner's is the yaw of its kinematic vehicle (no rear-axle
slip), which a real car on the same path cannot have (it differs by the rear slip angle).
The path is extended straight beyond both ends along its end directions, so a car that has
finished the manoeuvre keeps tracking the final line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from controller.types import Plan

MAX_PIECE = 0.25  # m, longest piece of the resampled path
_EXTENSION = 1.0e4  # m, length of the straight extensions beyond the plan's ends


@dataclass(frozen=True)
class PathPoint:
    """The ego's projection onto the path."""

    s: float  # arc length along the path (0 at the plan's first sample), m
    lateral_error: float  # CG minus path, normal to the path, left positive, m
    heading: float  # direction of the path (its tangent) at the projection, rad
    curvature: float  # path curvature at the projection, 1/m


class PathFrame:
    """Projects points onto one Plan's path and looks up its curvature along the arc length."""

    def __init__(self, plan: Plan) -> None:
        t = np.asarray(plan.t, dtype=float)
        x = np.asarray(plan.x, dtype=float)
        y = np.asarray(plan.y, dtype=float)
        n = t.size
        if n < 2 or x.size != n or y.size != n:
            raise ValueError(
                f"Plan: t, x and y need the same length >= 2, got {t.size}, {x.size}, {y.size}"
            )
        if not all(np.all(np.isfinite(a)) for a in (t, x, y)):
            raise ValueError("Plan: t, x and y must be finite")
        if np.any(_steps(t) <= 0.0):
            raise ValueError("Plan: t must increase strictly")
        chords = np.hypot(_steps(x), _steps(y))
        if chords.sum() <= 0.0:
            raise ValueError("Plan: the path has no length")
        if chords.max() <= MAX_PIECE:  # fine enough already: derivatives by differences
            px, py = x, y
            dx, dy = np.gradient(x, t), np.gradient(y, t)
            ddx, ddy = np.gradient(dx, t), np.gradient(dy, t)
        else:
            fine = np.linspace(t[0], t[-1], int(math.ceil(1.2 * chords.sum() / MAX_PIECE)) + 1)
            (px, py), (dx, dy), (ddx, ddy) = _spline_samples(t, np.column_stack([x, y]), fine)
        speed = np.hypot(dx, dy)
        if np.any(speed <= 0.0):
            raise ValueError("Plan: the path stops (zero speed along it)")
        tangent = _unwrapped(np.arctan2(dy, dx))
        curvature = (dx * ddy - dy * ddx) / speed**3
        t0, t1 = tangent[0], tangent[-1]
        self._x = np.concatenate(
            ([px[0] - _EXTENSION * np.cos(t0)], px, [px[-1] + _EXTENSION * np.cos(t1)])
        )
        self._y = np.concatenate(
            ([py[0] - _EXTENSION * np.sin(t0)], py, [py[-1] + _EXTENSION * np.sin(t1)])
        )
        self._tangent = np.concatenate(([t0], tangent, [t1]))
        self._curvature = np.concatenate(([0.0], curvature, [0.0]))
        self._dx = _steps(self._x)
        self._dy = _steps(self._y)
        self._seg_len2 = self._dx**2 + self._dy**2
        self._x0, self._y0 = self._x[:-1], self._y[:-1]
        self._work = tuple(np.empty(self._dx.size) for _ in range(4))
        self._s = np.concatenate(([0.0], np.cumsum(np.sqrt(self._seg_len2)))) - _EXTENSION
        # beyond the plan's ends the curvature is zero
        self._s_inner = self._s.copy()
        self._s_inner[0] = self._s[1] - 1e-9
        self._s_inner[-1] = self._s[-2] + 1e-9

    def project(self, x: float, y: float) -> PathPoint:
        """The nearest point of the path to (x, y)."""
        # ufuncs into buffers kept per frame: np.clip and fresh arrays cost more than the work
        px, py, t, e = self._work
        np.subtract(x, self._x0, out=px)
        np.subtract(y, self._y0, out=py)
        np.multiply(px, self._dx, out=t)
        np.multiply(py, self._dy, out=e)
        np.add(t, e, out=t)
        np.divide(t, self._seg_len2, out=t)
        np.maximum(0.0, t, out=t)  # in this order it keeps -0.0 as np.clip does
        np.minimum(t, 1.0, out=t)
        ex = px - t * self._dx
        ey = py - t * self._dy
        np.multiply(ex, ex, out=e)
        np.multiply(ey, ey, out=ey)
        np.add(e, ey, out=e)
        i = int(e.argmin())
        ti = float(t[i])
        seg_len = math.sqrt(self._seg_len2[i])
        dx, dy = float(self._dx[i]), float(self._dy[i])
        cross = (dx * float(py[i]) - dy * float(px[i])) / seg_len
        s = float(self._s[i]) + ti * seg_len
        t0, t1 = float(self._tangent[i]), float(self._tangent[i + 1])
        heading = t0 + ti * (t1 - t0)
        return PathPoint(
            s=s, lateral_error=cross, heading=heading, curvature=float(self.curvature(s))
        )

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Path curvature at arc length(s) s; zero beyond the plan's ends."""
        return np.interp(s, self._s_inner, self._curvature, left=0.0, right=0.0)


def _spline_samples(
    t: np.ndarray, values: np.ndarray, at: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second derivative (each (k, len(at))) at the times `at` of the not-a-knot
    cubic spline through the columns of `values` (n, k) over the increasing times t (n)."""
    if t.size < 4:  # a line or a parabola: the general class (scipy.interpolate is slow to import)
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(t, values)
        return spline(at).T, spline(at, 1).T, spline(at, 2).T
    h = _steps(t)
    hc = h[:, None]
    chord = (values[1:] - values[:-1]) / hc
    # the slopes: tridiagonal continuity of the second derivative, not-a-knot at both ends
    d0, d1 = t[2] - t[0], t[-1] - t[-3]
    lower = np.concatenate((h[1:], [d1]))
    diagonal = np.concatenate(([h[1]], 2 * (h[:-1] + h[1:]), [h[-2]]))
    upper = np.concatenate(([d0], h[:-1]))
    rhs = np.empty(values.shape)
    rhs[1:-1] = 3 * (hc[1:] * chord[:-1] + hc[:-1] * chord[1:])
    rhs[0] = ((hc[0] + 2 * d0) * hc[1] * chord[0] + hc[0] ** 2 * chord[1]) / d0
    rhs[-1] = (hc[-1] ** 2 * chord[-2] + (2 * d1 + hc[-1]) * hc[-2] * chord[-1]) / d1
    *_, slope, info = lapack.dgtsv(
        lower, diagonal, upper, rhs, overwrite_dl=1, overwrite_d=1, overwrite_du=1, overwrite_b=1
    )
    if info != 0:
        raise ValueError(f"Plan: the spline's slope equations are singular (LAPACK info {info})")
    # each piece c3 + c2 u + c1 u^2 + c0 u^3 in u = time since the piece's start
    excess = (slope[:-1] + slope[1:] - 2 * chord) / hc
    c0, c1, c2, c3 = excess / hc, (chord - slope[:-1]) / hc - excess, slope[:-1], values[:-1]
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, t.size - 2)
    u = (at - t[i])[:, None]
    u2 = u * u
    c0, c1, c2, c3 = c0[i], c1[i], c2[i], c3[i]
    value = c3 + c2 * u + c1 * u2 + c0 * (u2 * u)
    first = c2 + c1 * u * 2.0 + c0 * u2 * 3.0
    second = c1 * 2.0 + c0 * u * 6.0
    return value.T, first.T, second.T


def _steps(a: np.ndarray) -> np.ndarray:
    """np.diff of a 1-D array without its general-case overhead (this runs on every new plan)."""
    return a[1:] - a[:-1]


def _unwrapped(angle: np.ndarray) -> np.ndarray:
    """Angles made continuous (steps of 2 pi removed), cheaper than np.unwrap."""
    step = _steps(angle)
    step = (step + math.pi) % (2.0 * math.pi) - math.pi
    return angle[0] + np.concatenate(([0.0], np.cumsum(step)))
