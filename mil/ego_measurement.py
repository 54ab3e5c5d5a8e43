"""What the controller measures of its own vehicle and road: the ego state from the plant's
outputs (ideal ego sensors) and the friction estimate, which can be wrong (`road.friction_estimate`
scales the true friction, issue 14)."""

from __future__ import annotations

from typing import Any

from controller.types import EgoState
from models.road import RoadSpec


def ego_state(out: Any, t: float) -> EgoState:
    """`out` is a `models.plant.PlantOutputs` (or anything with its fields); `t` the loop's time,
    passed in so that the controller sees the exact communication-grid time."""
    return EgoState(
        t=t,
        x=out.x,
        y=out.y,
        yaw=out.yaw,
        vx=out.vx,
        vy=out.vy,
        yaw_rate=out.yaw_rate,
        ax=out.ax,
        ay=out.ay,
        road_wheel_angle=out.road_wheel_angle,
        steering_wheel_angle=out.steering_wheel_angle,
    )


def friction_estimate(road: RoadSpec, x: float) -> float:
    """The friction the controller is told at road position `x`: the true one times the
    scenario's estimate factor."""
    return road.mu_at(x) * road.friction_estimate
