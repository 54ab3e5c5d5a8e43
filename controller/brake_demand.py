"""How long the brake demand has been commanded at a level: the elapsed time a braking
prediction needs (issue 14).

A prediction of braking at a deceleration made while that demand is already commanded must
count only the dead time and build-up still ahead; restarting them every cycle makes a full
braking that avoids look as if it collided a moment later. The controller records the demand it
commands each cycle; `elapsed` is the time since the demand has been at least a level without a
break.

`in_flight` is what the demands already commanded will still do: by the profile's brake model
(each demand acts after the dead time and builds up over the build-up time, so the level is the
mean of the demand over the build-up window one dead time back), the level they give at future
instants if no demand followed. Escalating a demand adds to that level; it does not restart it.
"""

from __future__ import annotations

from collections import deque

import numpy as np

_TOLERANCE = 1e-6  # m/s^2, a demand this much below a level still counts as at it
_MIN_WINDOW = 1e-3  # s, the shortest build-up window of `in_flight`


class BrakeDemandLog:
    """The brake demands commanded over the last `window` seconds (older ones do not matter:
    the elapsed time is only needed up to the dead time plus the build-up)."""

    def __init__(self, window: float) -> None:
        if not window > 0.0:
            raise ValueError(f"BrakeDemandLog: window must be > 0 s, got {window!r}")
        self._window = window
        self._log: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        self._log.clear()

    def record(self, t: float, demand: float) -> None:
        """The brake demand (m/s^2, >= 0) commanded at time `t` (s), held until the next one."""
        self._log.append((t, demand))
        while len(self._log) > 1 and self._log[1][0] <= t - self._window:
            self._log.popleft()

    def elapsed(self, t: float, level: float) -> float:
        """Seconds (up to the window) since the demand has been at least `level` without a
        break, counted from its first cycle; 0 when the last demand is below it."""
        since = None
        for t_k, demand in reversed(self._log):
            if demand < level - _TOLERANCE:
                break
            since = t_k
        if since is None:
            return 0.0
        return min(t - since, self._window)

    def in_flight(self, t: float, ahead: np.ndarray, tau1: float, tau2: float) -> np.ndarray:
        """The brake level (m/s^2) the demands commanded before `t` give at `t + ahead` (s) by the
        dead time `tau1` and the linear build-up over `tau2`, each demand held until the next
        one and none after `t`: the mean demand over [t + ahead - tau1 - tau2, t + ahead - tau1]
        (a window of at least 1 ms, so that no build-up is a step)."""
        level = np.zeros(np.shape(ahead))
        width = max(tau2, _MIN_WINDOW)
        hi = t + np.asarray(ahead, dtype=float) - tau1
        lo = hi - width
        ends = [t_k for t_k, _ in self._log][1:] + [t]
        held = [
            (t_k, demand, end)
            for (t_k, demand), end in zip(self._log, ends, strict=True)
            if demand > 0.0 and end > t_k
        ]
        if held:  # every demand's window at once (K, N), added in the log's order as before
            start, demand, end = np.array(held, dtype=float).T[:, :, None]
            for part in demand * np.clip(np.minimum(hi, end) - np.maximum(lo, start), 0.0, None):
                level += part
        return level / width
