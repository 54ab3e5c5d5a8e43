"""Issue 18 (task C): a lane return's derivative coefficients are made once per return; `at`
gives what the formula with `polyder` in every call gives, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from controller.lane_return import LaneReturn


def _at_inline(r: LaneReturn, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phase = np.clip((x - r.x0) / r.length, 0.0, 1.0)
    inside = (x >= r.x0) & (x <= r.x0 + r.length)
    c = np.asarray(r.coeffs)
    y = np.where(x <= r.x0 + r.length, r.centre + P.polyval(phase, c), r.centre)
    dy = np.where(inside, P.polyval(phase, P.polyder(c)) / r.length, 0.0)
    ddy = np.where(inside, P.polyval(phase, P.polyder(c, 2)) / r.length**2, 0.0)
    return y, dy, ddy


@pytest.mark.req("PRQ-004")
def test_a_lane_returns_reference_equals_the_per_call_derivatives() -> None:
    rng = np.random.default_rng(18)
    for _ in range(200):
        coeffs = tuple(float(v) for v in rng.standard_normal(6) * rng.uniform(0.01, 5.0))
        r = LaneReturn(float(rng.uniform(-5, 5)), float(rng.uniform(-50, 500)),
                       float(rng.uniform(5, 300)), coeffs)  # fmt: skip
        for _ in range(3):  # a renewed plan asks the same return again
            x = r.x0 + rng.uniform(-20.0, 1.2 * r.length, 61)
            for got, want in zip(r.at(x), _at_inline(r, x), strict=True):
                assert got.tobytes() == want.tobytes()
