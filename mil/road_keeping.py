"""Road keeping and stability of the ego: one definition of "on the road" and of a spin.

On the road means the ego's footprint, its rectangle turned to its yaw, lies between the road's
outer edges; the excursion is how far the rectangle's lowest or highest point along road y
reaches beyond them (0 on the road). The closed-loop KPIs (`mil.kpis`) and the what-if branches'
`on_road` (`mil.whatif.branches`) both use it. A spin is a body slip angle at the centre of
gravity above `SPIN_SLIP` while faster than `SLIP_SPEED`: beyond about 10 degrees on a dry road
an average driver can no longer catch the car (van Zanten, Bosch ESP Systems: 5 Years of
Experience, SAE 2000-01-1633), and its tires no longer give more side force with more slip.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mil.loop import EgoGeometry
    from models.road import RoadSpec

SLIP_SPEED = 3.0  # m/s: below it the side slip angle (atan of v_y / v_x) is not defined enough
SPIN_SLIP = math.radians(10.0)  # rad


def footprint_band(
    y: np.ndarray | float, yaw: np.ndarray | float, geometry: EgoGeometry
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """The road-y centre of the footprint and its half extent along road y (CG y, yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    centre = y + (geometry.cg_to_front - 0.5 * geometry.length) * s
    half = 0.5 * geometry.length * np.abs(s) + 0.5 * geometry.width * np.abs(c)
    return centre, half


def edge_excursion(
    y: np.ndarray | float, yaw: np.ndarray | float, geometry: EgoGeometry, road: RoadSpec
) -> np.ndarray | float:
    """Per sample, how far the footprint reaches beyond the nearer road edge (<= 0: on the
    road, by that much inside)."""
    centre, half = footprint_band(y, yaw, geometry)
    return np.maximum(centre + half - road.y_left, road.y_right - (centre - half))


def road_excursion(y: np.ndarray, yaw: np.ndarray, geometry: EgoGeometry, road: RoadSpec) -> float:
    """The largest excursion of the footprint beyond the road edges over a run, m (0: on the
    road throughout)."""
    if y.size == 0:
        return 0.0
    return max(0.0, float(np.max(edge_excursion(y, yaw, geometry, road))))


def max_side_slip(side_slip: np.ndarray, speed: np.ndarray) -> float:
    """The largest body slip angle magnitude while faster than `SLIP_SPEED`, rad (0: never)."""
    moving = np.abs(side_slip[speed > SLIP_SPEED])
    return float(np.max(moving)) if moving.size else 0.0
