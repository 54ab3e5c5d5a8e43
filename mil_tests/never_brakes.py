"""A campaign runner whose controller is worse than braking by construction: it reports steering
from the first cycle (so the run has a trigger and a braking reference) but commands nothing,
the steering wheel held and the brake released, as the controller of issue 14 did once it had
committed to an evasion."""

from __future__ import annotations

from typing import Any

from controller.types import ActuatorCommand, ControllerInput, Diagnostics, Mode


class CommitsAndNeverBrakes:
    """Steer mode every cycle, no brake, no torque, the wheel where it is."""

    def reset(self) -> None:
        pass

    def step(self, inp: ControllerInput) -> tuple[ActuatorCommand, Diagnostics]:
        command = ActuatorCommand(inp.ego.steering_wheel_angle, 0.0, 0.0)
        return command, Diagnostics(mode=Mode.STEER, reason="fake: committed, never brakes")


def run(case: Any) -> dict[str, Any]:
    """The scenario loop with `CommitsAndNeverBrakes` instead of the controller."""
    from mil.runner import run_scenario
    from mil.scenario import load_scenario

    scenario = load_scenario(case.scenario, overrides=case.overrides)
    return dict(run_scenario(scenario, controller=CommitsAndNeverBrakes()).kpis)
