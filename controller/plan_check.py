"""The clearance an evasive plan keeps to every tracked object, predicted from now (issue 14).

Re-assessment every cycle: the ego follows its plan (the samples from now on), each object keeps
its present velocity, both are boxes aligned with their headings and bounded along and across
the road. A plan whose predicted clearance to any object falls below the margin (a car revealed
in the target lane, a track whose motion changed since the plan) is given up at once rather
than at the next replan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from common.geometry import half_extents
from controller.types import Plan, Target
from controller.vehicle import VehicleConfig


def plan_clearance(
    plan: Plan, targets: Sequence[Target], t: float, vehicle: VehicleConfig
) -> float:
    """Smallest predicted separation (m) of the ego along `plan` from time `t` on to any target:
    the larger of the along-road and across-road gaps between the bounding boxes, negative when
    they overlap; inf without targets or plan samples left."""
    keep = plan.t >= t - 1e-9
    if not targets or not keep.any():
        return math.inf
    dt = plan.t[keep] - t
    heading = plan.heading[keep]
    c, s = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    ahead = vehicle.cg_to_front - 0.5 * vehicle.length  # the box centre ahead of the CG
    cx = plan.x[keep] + ahead * np.cos(heading)
    cy = plan.y[keep] + ahead * np.sin(heading)
    ex = 0.5 * (vehicle.length * c + vehicle.width * s)
    ey = 0.5 * (vehicle.length * s + vehicle.width * c)
    best = math.inf
    for target in targets:
        hx, hy = half_extents(target.length, target.width, target.heading)
        sep_x = np.abs(target.x + target.vx * dt - cx) - (ex + hx)
        sep_y = np.abs(target.y + target.vy * dt - cy) - (ey + hy)
        best = min(best, float(np.min(np.maximum(sep_x, sep_y))))
    return best


def oriented_clearance(
    plan: Plan, targets: Sequence[Target], t: float, vehicle: VehicleConfig
) -> float:
    """`plan_clearance` between the boxes as they are turned (the `limit` profile): the largest
    gap along the four edge normals of the two rectangles and the road's axes (the
    separating-axis test; > 0 exactly when they do not overlap, never above their distance and
    never below `plan_clearance`), where the road-aligned bounds of a yawed ego alone cover
    more than the car."""
    keep = plan.t >= t - 1e-9
    if not targets or not keep.any():
        return math.inf
    dt = plan.t[keep] - t
    heading = plan.heading[keep]
    ahead = vehicle.cg_to_front - 0.5 * vehicle.length
    e = np.stack([np.cos(heading), np.sin(heading)], axis=-1)  # ego's axes, (m, 2) each
    f = np.stack([-e[:, 1], e[:, 0]], axis=-1)
    cx = plan.x[keep] + ahead * e[:, 0]
    cy = plan.y[keep] + ahead * e[:, 1]
    best = math.inf
    for target in targets:
        g = np.array([math.cos(target.heading), math.sin(target.heading)])
        h = np.array([-g[1], g[0]])
        dx = target.x + target.vx * dt - cx
        dy = target.y + target.vy * dt - cy
        gaps = []
        axes = (g, h, np.array([1.0, 0.0]), np.array([0.0, 1.0]))
        for n in (e, f, *(np.broadcast_to(a, e.shape) for a in axes)):
            reach = 0.5 * (
                vehicle.length * np.abs(np.sum(e * n, axis=1))
                + vehicle.width * np.abs(np.sum(f * n, axis=1))
                + target.length * np.abs(n @ g)
                + target.width * np.abs(n @ h)
            )
            gaps.append(np.abs(dx * n[:, 0] + dy * n[:, 1]) - reach)
        best = min(best, float(np.min(np.max(gaps, axis=0))))
    return best
