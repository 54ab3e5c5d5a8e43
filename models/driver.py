"""An optional driver who intervenes: from a time or gap on, holds a steering torque or a pedal.

The controller reads these inputs to detect the override and hand back control. The plant has no
steering-torque input, so the torque only signals the override; a brake pedal also brakes the
vehicle (pedal fraction times `full_pedal_decel`, by default the brake system's full demand, so
that a fully pressed pedal brakes at what the ABS allows), and the accelerator pedal adds drive
torque (fraction times `full_pedal_torque`).
"""

from __future__ import annotations

from dataclasses import dataclass

from models.actors import Trigger

FULL_PEDAL_DECEL = 15.0  # m/s^2: the brake system's full demand (the plant's declared maximum)


@dataclass(frozen=True)
class DriverAction:
    steer_torque: float = 0.0  # N m
    brake_pedal: float = 0.0  # 0..1
    accel_pedal: float = 0.0  # 0..1


@dataclass(frozen=True)
class DriverSpec:
    when: Trigger
    action: DriverAction
    full_pedal_decel: float = FULL_PEDAL_DECEL  # m/s^2 at a fully pressed brake pedal
    full_pedal_torque: float = 3000.0  # N m at the driven axle at full accelerator


class Driver:
    """Idle until the trigger fires, then holds its action to the end of the run."""

    def __init__(self, spec: DriverSpec | None) -> None:
        self.spec = spec
        self.active_since: float | None = None

    def step(self, t: float, gap: float) -> DriverAction:
        if self.spec is None:
            return DriverAction()
        if self.active_since is None and self.spec.when.fired(t, gap):
            self.active_since = t
        return self.spec.action if self.active_since is not None else DriverAction()

    def brake_decel(self, action: DriverAction) -> float:
        return 0.0 if self.spec is None else action.brake_pedal * self.spec.full_pedal_decel

    def drive_torque(self, action: DriverAction) -> float:
        return 0.0 if self.spec is None else action.accel_pedal * self.spec.full_pedal_torque
