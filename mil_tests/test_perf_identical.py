"""Issue 18, third pass: each cheaper call the loop now makes gives what the general call it
replaces gives, bit for bit (the golden master checks the whole runs; these the paths a run may
not reach, such as a singular matrix)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.tracking import _inverse, _slogdet


def _spd_stacks(seed: int, m: int, count: int) -> list[np.ndarray]:
    """Stacks of two symmetric positive definite m x m matrices, as an innovation covariance
    H P H^T + R is (a Gram matrix plus a positive diagonal)."""
    rng = np.random.default_rng(seed)
    stacks = []
    for _ in range(count):
        a = rng.standard_normal((2, m, 6)) * rng.uniform(0.01, 10.0)
        stacks.append(a @ a.transpose(0, 2, 1) + np.diag(rng.uniform(0.01, 1.0, m)))
    return stacks


@pytest.mark.req("PRP-020")
@pytest.mark.parametrize("m", [4, 2])
def test_tracker_inverse_and_log_determinant_equal_numpys(m: int) -> None:
    for s in _spd_stacks(20 + m, m, 500):
        sign, logdet = _slogdet(s)
        expected = np.linalg.slogdet(s)
        assert np.array_equal(sign, expected.sign) and np.array_equal(logdet, expected.logabsdet)
        assert np.array_equal(_inverse(s, sign), np.linalg.inv(s))


@pytest.mark.req("PRP-020")
def test_tracker_inverse_refuses_a_singular_matrix_as_numpy_does() -> None:
    s = _spd_stacks(7, 4, 1)[0]
    s[1] = np.outer([1.0, 2.0, 0.0, 1.0], [1.0, 2.0, 0.0, 1.0])  # rank one: singular
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(s)
    with pytest.raises(np.linalg.LinAlgError, match="Singular matrix"):
        _inverse(s, _slogdet(s)[0])
