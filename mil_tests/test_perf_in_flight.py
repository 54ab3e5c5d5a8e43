"""Issue 18 (task C): the brake level in flight from one array equals the loop it replaces."""

from __future__ import annotations

import random

import numpy as np
import pytest

from controller.brake_demand import _MIN_WINDOW, BrakeDemandLog


def _looped(log: BrakeDemandLog, t: float, ahead: np.ndarray, tau1: float, tau2: float):
    """`in_flight` as it was: one np.clip and one addition per demand, in the log's order."""
    level = np.zeros(np.shape(ahead))
    width = max(tau2, _MIN_WINDOW)
    hi = t + np.asarray(ahead, dtype=float) - tau1
    lo = hi - width
    entries = list(log._log)
    ends = [t_k for t_k, _ in entries][1:] + [t]
    for (t_k, demand), end in zip(entries, ends, strict=True):
        if demand > 0.0 and end > t_k:
            level += demand * np.clip(np.minimum(hi, end) - np.maximum(lo, t_k), 0.0, None)
    return level / width


@pytest.mark.req("PRQ-002")
def test_the_level_in_flight_equals_the_per_demand_loop() -> None:
    rng = random.Random(18)
    for _ in range(3000):
        log = BrakeDemandLog(rng.choice([0.5, 0.75, 1.0]))
        t = 0.0
        for k in range(rng.randint(1, 200)):
            t = round(k * 0.01, 10) if rng.random() < 0.8 else t + rng.random() * 0.02
            log.record(t, rng.choice([0.0, 0.0, -0.0, 4.0, 7.0, 9.81 * rng.random()]))
        now = t + rng.choice([0.0, 0.01, 0.003])
        ahead = np.arange(0.0, rng.uniform(0.02, 4.0), 0.02)
        tau1, tau2 = rng.choice([(0.35, 0.3), (0.2, 0.0), (0.0, 0.3)])
        got = log.in_flight(now, ahead, tau1, tau2)
        assert got.tobytes() == _looped(log, now, ahead, tau1, tau2).tobytes()
