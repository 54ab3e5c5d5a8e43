"""Reference branches played from a fork, each with the controller off and a fixed command law.

`none` (no action), `brake` (full brake pedal through the plant's brake system and ABS, the
steering wheel held), `steer_left`/`steer_right` (the plant's best open-loop escape to that side,
found by a small deterministic search over `SteerLaw`s), `brake_steer_left`/`brake_steer_right`
(the same with full braking: the tires share their friction between the two), and `controller`
(the controller's own recorded commands from the fork: the original run itself).

A steering candidate counts only while the ego's footprint stays between the road edges
(`mil.road_keeping`, the closed-loop KPIs' definition) and its lateral acceleration within 5 %
of mu*g (mu under the front axle); among those the search keeps the one with the largest
clearance to every object, or, when every one collides, the lowest impact speed. The
straight-ahead law (no pulse, heading held) is always a candidate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.constants import G
from mil.loop import ControllerLike, Fork, Loop, Recording
from mil.road_keeping import edge_excursion
from mil.whatif.laws import HoldLaw, SteerLaw, full_brake_driver
from mil.whatif.timeline import Replay

STEER_BRANCHES = ("steer_left", "steer_right", "brake_steer_left", "brake_steer_right")
BRANCH_NAMES = ("none", "brake", *STEER_BRANCHES, "controller")
AY_FRACTIONS = (1.6, 1.2, 0.8)  # of mu*g: the pulse's kinematic (no understeer) ay
PULSES = (0.4, 0.6, 0.9, 1.3)  # s, duration of each of the two steering pulses
FRICTION_TOLERANCE = 1.05  # a candidate's |ay| may exceed mu*g by 5 % (tire peak, load transfer)
MAX_WHEEL = 9.0  # rad of steering wheel off its angle at the fork (about 1.4 turns)


@dataclass(frozen=True)
class Outcome:
    """What one branch gave; `max_abs_ay` and `max_decel` are over the branch (from the fork)."""

    name: str
    collision: bool
    impact_speed: float
    min_distance: float | None
    max_abs_ay: float
    max_decel: float
    on_road: bool
    within_friction: bool
    law: str
    recording: Recording = field(repr=False, compare=False)

    def as_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "collision": self.collision,
            "impact_speed": self.impact_speed,
            "min_distance": self.min_distance,
            "max_abs_ay": self.max_abs_ay,
            "max_decel": self.max_decel,
            "on_road": self.on_road,
            "within_friction": self.within_friction,
            "law": self.law,
        }

    def rank(self) -> tuple[int, float]:
        """Larger is better: avoiding first, then clearance; colliding, a lower impact speed."""
        if self.collision:
            return (0, -self.impact_speed)
        return (1, self.min_distance if self.min_distance is not None else math.inf)


def best(outcomes: list[Outcome]) -> Outcome:
    return max(outcomes, key=Outcome.rank)


class Brancher:
    """Plays branches from forks of one scenario on one plant instance (set to each fork's
    state in turn). `vehicle` is the plant's applied parameter set (steering ratio, axles)."""

    def __init__(
        self, plant: Any, make_inputs: Callable[..., Any], vehicle: Mapping[str, float]
    ) -> None:
        self.plant, self.make_inputs = plant, make_inputs
        self.steering_ratio = float(vehicle["steering_ratio"])
        self.wheelbase = float(vehicle["lf"]) + float(vehicle["lr"])

    def play(
        self,
        fork: Fork,
        name: str,
        law: ControllerLike,
        *,
        brake: bool = False,
        sense: bool = False,
        law_text: str = "",
        abort_invalid: bool = False,
        settle: bool = False,
        contact_only: bool = False,
    ) -> Outcome:
        """One branch to the scenario's end (or first contact). With `abort_invalid` it stops
        as soon as the ego leaves the road or exceeds the friction tolerance; with `settle`, as
        soon as nothing can come closer any more (see `settled`): collision and clearance are
        then final, the rest of the recording is not played. With `contact_only` only the
        collision counts: `min_distance` is then a lower bound (what a probe needs is cheaper)."""
        driver = full_brake_driver(fork.t) if brake else None
        loop = Loop.resume(fork, self.plant, self.make_inputs, law, sense=sense, driver=driver)
        loop.monitor.track_distance = not contact_only
        road, g = fork.scenario.road, fork.geometry
        on_road = friction = True
        while not loop.done and on_road and friction:
            loop.step()
            if settle and settled(loop):
                break
            if abort_invalid:
                ego = loop.ego
                on_road = bool(edge_excursion(ego.y, ego.yaw, g, road) <= 0.0)
                mu = road.mu_at(ego.x + g.lf * math.cos(ego.yaw))
                friction = abs(ego.ay) <= FRICTION_TOLERANCE * mu * G
        return _outcome(name, fork, loop.recording(), law_text, on_road, friction)

    def reference(
        self, fork: Fork, name: str, commands: Mapping[int, Any] | None = None
    ) -> Outcome:
        """The named reference branch from `fork` (`controller` replays `commands`)."""
        if name == "none":
            torque = fork.cmd.drive_torque
            return self.play(fork, name, HoldLaw(name, torque), law_text=f"torque {torque:.0f} N m")
        if name == "brake":
            return self.play(fork, name, HoldLaw(name, 0.0), brake=True, law_text="full pedal")
        if name == "controller":
            if commands is None:
                raise ValueError("the controller branch needs the run's recorded commands")
            replay = Replay(commands, fork.config.step)
            return self.play(fork, name, replay, sense=True, law_text="recorded commands")
        if name in STEER_BRANCHES:
            return self.escape(fork, name)
        raise ValueError(f"unknown branch {name!r}; branches: {', '.join(BRANCH_NAMES)}")

    def escape(self, fork: Fork, name: str, first_avoiding: bool = False) -> Outcome:
        """The best steering candidate of `name`; with `first_avoiding`, the first valid one
        that avoids every collision (enough to know that steering still avoids)."""
        side = 1.0 if name.endswith("left") else -1.0
        brake = name.startswith("brake_")
        found: list[tuple[Outcome, SteerLaw]] = []
        laws = self.candidates(fork, name, side)
        for law in laws:
            o = self.play(
                fork,
                name,
                law,
                brake=brake,
                law_text=_law_text(law),
                abort_invalid=True,
                settle=True,
                contact_only=first_avoiding,
            )
            if not (o.on_road and o.within_friction):
                continue
            if first_avoiding and not o.collision:
                return o
            found.append((o, law))
        found.sort(key=lambda item: item[0].rank(), reverse=True)
        for _, law in found:  # the best candidate played to the end must stay valid too
            o = self.play(fork, name, law, brake=brake, law_text=_law_text(law))
            if o.on_road and o.within_friction:
                return o
        # even straight ahead leaves the road or the friction: report it as it is
        return self.play(fork, name, laws[0], brake=brake, law_text=_law_text(laws[0]))

    def candidates(self, fork: Fork, name: str, side: float) -> list[SteerLaw]:
        """Straight ahead first, then pulses of each nominal lateral acceleration and length."""
        out = fork.out
        v = max(math.hypot(out.vx, out.vy), 1.0)
        mu = fork.scenario.road.mu_at(out.x + fork.geometry.lf * math.cos(out.yaw))
        common = dict(
            name=name,
            t0=fork.t,
            wheel0=out.steering_wheel_angle,
            steering_ratio=self.steering_ratio,
            wheelbase=self.wheelbase,
        )
        laws = [SteerLaw(amplitude=0.0, pulse=0.0, **common)]
        for f in AY_FRACTIONS:
            wheel = min(self.steering_ratio * self.wheelbase * f * mu * G / v**2, MAX_WHEEL)
            laws += [SteerLaw(amplitude=side * wheel, pulse=p, **common) for p in PULSES]
        return laws


def settled(loop: Loop) -> bool:
    """No actor can come closer to the ego: every one moves freely (`Actor.is_free`) and either all
    are at rest with the ego at rest, or each is behind the ego's rear, not faster along the road
    and not accelerating."""
    if not all(a.is_free for a in loop.actors):
        return False
    ego, g = loop.ego, loop.geometry
    speed = math.hypot(ego.vx, ego.vy)
    if speed < 1e-3 and all(a.state.speed == 0.0 for a in loop.actors):
        return True
    rear = ego.x + (g.cg_to_front - g.length) * math.cos(ego.yaw) - 0.5 * g.width
    v_ego = ego.vx * math.cos(ego.yaw) - ego.vy * math.sin(ego.yaw)
    for a in loop.actors:
        st = a.state
        ahead = st.x + 0.5 * math.hypot(a.spec.length, a.spec.width)
        if ahead >= rear or st.vx > v_ego or st.accel > 0.0:
            return False
    return True


def _law_text(law: SteerLaw) -> str:
    return f"wheel {law.amplitude:+.3f} rad for 2 x {law.pulse:.2f} s, then heading hold"


def _outcome(
    name: str, fork: Fork, rec: Recording, law: str, on_road: bool, friction: bool
) -> Outcome:
    """The branch's figures; `on_road` and `friction` False when it was stopped for that."""
    d, k = rec.data, fork.k
    g, road = fork.geometry, fork.scenario.road
    on_road &= bool(np.all(edge_excursion(d["y"][k:], d["yaw"][k:], g, road) <= 0.0))
    contact = rec.contact
    ax, ay = d["ax"][k:], d["ay"][k:]
    friction &= bool(np.all(np.abs(ay) <= FRICTION_TOLERANCE * d["mu"][k:] * G))
    return Outcome(
        name=name,
        collision=contact is not None,
        impact_speed=contact.impact_speed if contact is not None else 0.0,
        min_distance=float(rec.min_distance) if math.isfinite(rec.min_distance) else None,
        max_abs_ay=float(np.max(np.abs(ay))) if ay.size else 0.0,
        max_decel=max(0.0, float(-np.min(ax))) if ax.size else 0.0,
        on_road=on_road,
        within_friction=friction,
        law=law,
        recording=rec,
    )
