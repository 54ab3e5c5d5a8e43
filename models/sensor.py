"""The ego's object sensor: what of the other road users reaches the controller, and when.

Each cycle the sensor measures every actor that is revealed (see `ActorSpec.visible`), within
`range` of the ego front bumper and inside the field of view (`fov`, full angle about the ego's
heading). A measurement is the actor's footprint centre relative to the ego front bumper and its
velocity over ground, both in the ego's body axes, plus Gaussian noise (`noise_position`,
`noise_speed`, 1 sigma per axis). Each measured object is lost with probability `dropout`
per cycle. A frame measured at t is delivered at the first cycle at or after t + `latency`.
The noise comes from one numpy Generator seeded with `seed`, drawn for every actor every cycle
in actor order, so the same scenario and seed give the same object lists.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.actors import Actor


@dataclass(frozen=True)
class SensorSpec:
    range: float = 150.0  # m
    fov: float = 2.0 * math.pi  # rad, full angle; 2*pi sees all around
    noise_position: float = 0.0  # m, 1 sigma
    noise_speed: float = 0.0  # m/s, 1 sigma
    latency: float = 0.0  # s
    dropout: float = 0.0  # probability per object and cycle
    seed: int = 1


@dataclass(frozen=True)
class EgoPose:
    """Where the sensor sits: the ego front bumper's centre and the ego's yaw (road frame)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Detection:
    """One measured object, relative to the ego front bumper in the ego's body axes."""

    id: int
    t_measured: float
    x: float
    y: float
    vx: float
    vy: float
    length: float
    width: float
    heading: float  # relative to the ego's yaw
    cls: str


class Sensor:
    def __init__(self, spec: SensorSpec) -> None:
        self.spec = spec
        self._rng: np.random.Generator | None = np.random.default_rng(spec.seed)
        # a fork's copy keeps the generator's kind and state and builds it on first use: most
        # forks (the run's checkpoints) are never resumed, and a bit generator costs ~50 us
        self._rng_copy: tuple[type, dict[str, Any]] | None = None
        self._queue: deque[tuple[float, tuple[Detection, ...]]] = deque()
        self._delivered: tuple[Detection, ...] = ()

    def __deepcopy__(self, memo: dict) -> Sensor:
        """An independent sensor in the same state (a bench fork): the random generator's state
        copied (a third of a generic deep copy's time), the frames shared (immutable)."""
        twin = Sensor.__new__(Sensor)
        twin.spec = self.spec
        twin._rng = None
        if self._rng is None:
            twin._rng_copy = self._rng_copy
        else:
            bits = self._rng.bit_generator
            twin._rng_copy = (type(bits), bits.state)
        twin._queue = deque(self._queue)
        twin._delivered = self._delivered
        memo[id(self)] = twin
        return twin

    def _generator(self) -> np.random.Generator:
        """The random generator, built from the copied state on a fork's first use."""
        if self._rng is None:
            kind, state = self._rng_copy
            bits = kind()
            bits.state = state
            self._rng, self._rng_copy = np.random.Generator(bits), None
        return self._rng

    def _in_view(self, rx: float, ry: float) -> bool:
        if math.hypot(rx, ry) > self.spec.range:
            return False
        return self.spec.fov >= 2.0 * math.pi or abs(math.atan2(ry, rx)) <= 0.5 * self.spec.fov

    def _frame(self, t: float, pose: EgoPose, actors: Sequence[Actor]) -> tuple[Detection, ...]:
        spec = self.spec
        # drawn as arrays (the generator's order), read as Python floats (cheaper per element)
        rng = self._generator()
        noise = rng.standard_normal((len(actors), 4)).tolist()
        lost = (rng.random(len(actors)) < spec.dropout).tolist()
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        out = []
        for i, actor in enumerate(actors):
            st = actor.state
            dx, dy = st.x - pose.x, st.y - pose.y
            rx, ry = c * dx + s * dy, -s * dx + c * dy
            if not actor.revealed or lost[i] or not self._in_view(rx, ry):
                continue
            vx, vy = st.vx, st.vy
            out.append(
                Detection(
                    id=i + 1,
                    t_measured=t,
                    x=rx + spec.noise_position * noise[i][0],
                    y=ry + spec.noise_position * noise[i][1],
                    vx=c * vx + s * vy + spec.noise_speed * noise[i][2],
                    vy=-s * vx + c * vy + spec.noise_speed * noise[i][3],
                    length=actor.spec.length,
                    width=actor.spec.width,
                    heading=st.heading - pose.yaw,
                    cls=actor.spec.type,
                )
            )
        return tuple(out)

    def measure(self, t: float, pose: EgoPose, actors: Sequence[Actor]) -> tuple[Detection, ...]:
        """Measure at `t` and return the frame delivered at `t` (the latest one due)."""
        self._queue.append((t + self.spec.latency, self._frame(t, pose, actors)))
        while self._queue and self._queue[0][0] <= t + 1e-9:
            self._delivered = self._queue.popleft()[1]
        return self._delivered
