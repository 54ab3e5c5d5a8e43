"""The controller's measured ego state from the plant's outputs (ideal ego sensors)."""

from __future__ import annotations

from typing import Any

from controller.types import EgoState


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
