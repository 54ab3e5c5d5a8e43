"""Small stand-ins for the plant and the controller, to test the bench's loop on its own.

The fake plant is a kinematic single-track model with no actuator delay; the fake controller
brakes at a fixed deceleration once an object is within a gap. Both record what they were given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

from controller.types import (
    ActuatorCommand,
    ControllerInput,
    Diagnostics,
    Mode,
)
from mil.loop import EgoGeometry

GEOMETRY = EgoGeometry(length=4.8, width=1.8, cg_to_front=2.2, lf=1.3, lr=1.5)


@dataclass(frozen=True)
class FakeInputs:
    steering_wheel_angle: float
    brake_decel: float
    drive_torque: float
    mu: tuple[float, float, float, float]


@dataclass(frozen=True)
class FakeOutputs:
    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float
    ax: float
    ay: float
    road_wheel_angle: float
    steering_wheel_angle: float
    side_slip: float


class FakePlant:
    vehicle = SimpleNamespace(**GEOMETRY.__dict__)
    ratio = 16.0

    def __init__(self, x0: float = -2.2, y0: float = 0.0, v0: float = 20.0) -> None:
        self.reset(x0=x0, y0=y0, yaw0=0.0, v0=v0)

    def reset(self, x0: float, y0: float, yaw0: float, v0: float) -> None:
        self.t, self.x, self.y, self.yaw, self.v = 0.0, x0, y0, yaw0, v0
        self.log: list[tuple[float, FakeInputs, float]] = []
        self.outputs = self._outputs(0.0, 0.0, 0.0, 0.0)

    def _outputs(self, a: float, yaw_rate: float, delta: float, swa: float) -> FakeOutputs:
        return FakeOutputs(
            t=self.t,
            x=self.x,
            y=self.y,
            yaw=self.yaw,
            vx=self.v,
            vy=0.0,
            yaw_rate=yaw_rate,
            ax=a,
            ay=self.v * yaw_rate,
            road_wheel_angle=delta,
            steering_wheel_angle=swa,
            side_slip=0.0,
        )

    def step(self, inputs: FakeInputs, h: float) -> FakeOutputs:
        self.log.append((self.t, inputs, h))
        delta = inputs.steering_wheel_angle / self.ratio
        a = -inputs.brake_decel if self.v > 0.0 else 0.0
        a = max(a, -self.v / h)
        yaw_rate = self.v * math.tan(delta) / (GEOMETRY.lf + GEOMETRY.lr)
        self.x += self.v * math.cos(self.yaw) * h + 0.5 * a * h * h * math.cos(self.yaw)
        self.y += self.v * math.sin(self.yaw) * h
        self.yaw += yaw_rate * h
        self.v += a * h
        self.t += h
        self.outputs = self._outputs(a, yaw_rate, delta, inputs.steering_wheel_angle)
        return self.outputs


class BrakeWhenClose:
    """Brakes at `decel` once an object in the lane is within `gap`; holds a steering angle."""

    def __init__(self, gap: float = 30.0, decel: float = 6.0, steer: float = 0.0) -> None:
        self.gap, self.decel, self.steer = gap, decel, steer
        self.inputs: list[ControllerInput] = []

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        self.inputs.append(inp)
        near = [o for o in inp.objects if abs(o.y) < 2.0 and o.x - 0.5 * o.length <= self.gap]
        if near:
            g = min(o.x - 0.5 * o.length for o in near)
            cmd = ActuatorCommand(self.steer, self.decel, 0.0)
            return cmd, Diagnostics(
                Mode.BRAKE,
                "object close",
                target_id=near[0].id,
                gap=g,
                L_w=2 * self.gap,
                L_b=self.gap,
                L_s=0.5 * self.gap,
            )
        return ActuatorCommand(self.steer, 0.0, 0.0), Diagnostics(Mode.NORMAL, "clear")
