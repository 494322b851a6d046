"""The report's statistics."""

import pytest
from scipy.stats import chi2

from gcs.report import CHI2_3_95


def test_the_nees_band_is_chi_squared_with_three_degrees_of_freedom():
    assert CHI2_3_95 == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 3)), rel=1e-12)
