"""The chi-square quantile for an even number of degrees of freedom, for the tracker's gate.

For even k the distribution function has the closed form
`F(x) = 1 - exp(-x/2) * sum_{i < k/2} (x/2)^i / i!`, so the quantile is a one-dimensional root
found here by Newton's method; scipy.special's `gammaincinv` gives the same number but importing
scipy.special costs a single run about a quarter of a second.
"""

from __future__ import annotations

import math


def _tails(half_x: float, terms: int) -> tuple[float, float]:
    """(F(x), 1 - F(x)) for k = 2 * terms degrees of freedom at x = 2 * half_x, each summed
    directly (the lower tail by its series) so that neither loses digits by cancellation."""
    weight = math.exp(-half_x)
    upper, term = 0.0, 1.0
    for i in range(terms):
        if i:
            term *= half_x / i
        upper += term
    term *= half_x / terms  # (x/2)^(k/2) / (k/2)!, the lower tail's first term
    lower, i = term, terms
    while term > 1e-17 * lower:  # the terms fall once i > x/2
        i += 1
        term *= half_x / i
        lower += term
    return weight * lower, weight * upper


def chi_square_quantile(dof: int, probability: float) -> float:
    """The x with P(X <= x) = probability for X chi-square with `dof` (even, >= 2) degrees."""
    if dof < 2 or dof % 2:
        raise ValueError(f"chi_square_quantile: dof must be even and >= 2, got {dof}")
    if not 0.0 < probability < 1.0:
        raise ValueError(f"chi_square_quantile: probability must be in (0, 1), got {probability}")
    terms = dof // 2
    if terms == 1:
        return -2.0 * math.log1p(-probability)
    low = probability < 0.5  # Newton on the smaller tail, which is computed to full precision
    target = probability if low else 1.0 - probability
    half_x = float(terms)  # the mean of x/2
    for _ in range(200):
        lower, upper = _tails(half_x, terms)
        # dF/d(x/2) = exp(-x/2) (x/2)^(k/2-1) / (k/2-1)!
        density = math.exp(-half_x) * half_x ** (terms - 1) / math.factorial(terms - 1)
        step = (target - lower) / density if low else (upper - target) / density
        step = max(step, -0.5 * half_x)  # stay positive
        half_x += step
        if abs(step) <= 1e-15 * half_x:
            break
    return 2.0 * half_x
