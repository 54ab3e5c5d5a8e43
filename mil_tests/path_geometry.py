"""Independent tracking errors: the plant's CG pose against a plan's path, by geometry alone.

The controller reports its own lateral and heading errors; acceptance must not rest on those
alone. Here the reference path is rebuilt from the plan's (t, x, y) samples only (not its
heading, curvature or velocities): a cubic spline in t through x and y, sampled every 1 ms, then
taken as a polyline. Plans are sampled coarsely (the planner's every 0.05 s, 1.25 m at 25 m/s),
and a polyline through the raw samples would carry a chord error of L^2 kappa / 8 (2 mm at
kappa = 0.01 1/m, 8 mm at 0.1 s); at 1 ms (25 mm per segment) it is below a micrometre. The
spline is ours, not the controller's interpolation of the plan: between samples the two may
differ by the spline's own interpolation error, far below the bounds tested.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from controller.types import Plan

DENSE_STEP = 1e-3  # s between the polyline's vertices
# m past an end still counted alongside: 2 ms of travel at 25 m/s; a pose farther off was
# matched with the wrong plan
ALONGSIDE = 0.05
_CHUNK = 64  # poses per distance evaluation, to bound memory (poses x segments)


@dataclass(frozen=True)
class PathErrors:
    """Per pose: signed distance to the path (m, left positive), yaw minus the direction of the
    nearest segment (rad, wrapped to +-pi), and how far the pose is along the path before its
    start or after its end (m, 0 when alongside; when positive the distance is to an end point,
    but never less than the lateral error). A replanned path starts where the planner continues
    its previous one, a few cm beside the CG: on a path tilted by some 0.1 rad the pose's foot
    point then lies a few mm before the start, and the distance to the start overstates the error.
    """

    lateral: np.ndarray
    heading: np.ndarray
    past_end: np.ndarray


def dense_path(plan: Plan, step: float = DENSE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """The plan's (x, y) at every `step` s: a cubic spline in t through its own samples."""
    t = np.append(np.arange(plan.t[0], plan.t[-1], step), plan.t[-1])
    return CubicSpline(plan.t, plan.x)(t), CubicSpline(plan.t, plan.y)(t)


def path_errors(
    px: np.ndarray, py: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray
) -> PathErrors:
    """Errors of the poses (x, y, yaw) against the polyline through (px, py)."""
    ax, ay = px[:-1], py[:-1]
    dx, dy = np.diff(px), np.diff(py)
    length2 = dx**2 + dy**2
    lateral = np.empty(x.size)
    heading = np.empty(x.size)
    past_end = np.empty(x.size)
    for lo in range(0, x.size, _CHUNK):
        qx, qy = x[lo : lo + _CHUNK, None] - ax, y[lo : lo + _CHUNK, None] - ay
        along = (qx * dx + qy * dy) / length2
        u = np.clip(along, 0.0, 1.0)
        d2 = (qx - u * dx) ** 2 + (qy - u * dy) ** 2
        j = np.argmin(d2, axis=1)
        rows = np.arange(j.size)
        side = np.sign(dx[j] * qy[rows, j] - dy[j] * qx[rows, j])
        lateral[lo : lo + _CHUNK] = side * np.sqrt(d2[rows, j])
        direction = np.arctan2(dy[j], dx[j])
        heading[lo : lo + _CHUNK] = np.angle(np.exp(1j * (yaw[lo : lo + _CHUNK] - direction)))
        beyond = np.where(j == 0, -along[rows, j], 0.0)
        beyond = np.where(j == dx.size - 1, np.maximum(beyond, along[rows, j] - 1.0), beyond)
        past_end[lo : lo + _CHUNK] = np.maximum(beyond, 0.0) * np.sqrt(length2[j])
    return PathErrors(lateral, heading, past_end)
