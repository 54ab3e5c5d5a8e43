"""The tracker's gate: the chi-square quantile without scipy.special, against scipy.stats."""

from __future__ import annotations

import pytest
from scipy import stats

from controller.chi_square import chi_square_quantile


@pytest.mark.req("CA-TRK-008")
@pytest.mark.parametrize("dof", [2, 4, 6, 10])
@pytest.mark.parametrize("probability", [1e-9, 1e-3, 0.1, 0.5, 0.9, 0.9999, 1.0 - 1e-9])
def test_the_quantile_is_scipys_chi2_ppf(dof: int, probability: float) -> None:
    expected = stats.chi2.ppf(probability, dof)  # an independent implementation (cephes)
    assert chi_square_quantile(dof, probability) == pytest.approx(expected, rel=1e-13)


@pytest.mark.req("CA-TRK-008")
@pytest.mark.parametrize(
    ("dof", "probability", "message"),
    [(3, 0.9, "dof must be even"), (0, 0.9, "dof must be even"), (4, 1.0, "must be in (0, 1)")],
)
def test_an_odd_dof_or_a_probability_outside_0_1_is_refused(dof, probability, message) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        chi_square_quantile(dof, probability)
