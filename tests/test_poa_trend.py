"""Fig. 8's trend: the least-squares slope over (w, MG seed) points with a pairs-bootstrap CI."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.poa.trend import slope_ci
from evaluation.report.fig8 import fig8_slope


def test_points_on_a_line_give_its_slope_and_a_ci_of_it():
    s = slope_ci([0.0, 0.2, 0.4, 0.6], [1.0, 0.9, 0.8, 0.7])
    assert s.slope == pytest.approx(-0.5) and s.points == 4
    assert s.ci_low == pytest.approx(-0.5) and s.ci_high == pytest.approx(-0.5)


def test_the_ci_width_matches_the_least_squares_standard_error():
    """y = 2x + N(0, 0.5), n = 200, x uniform: SE = sigma / (sqrt(n) sd(x)). The bootstrap CI's half
    width estimates 1.96 SE; its relative error is about 1/sqrt(2n) = 5% from the sample plus
    about 2% from 2000 replicates, so a band of +-30% is about 5 standard errors wide."""
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 1, 200)
    y = 2 * x + rng.normal(0, 0.5, 200)
    s = slope_ci(x, y)
    se = 0.5 / (np.sqrt(200) * x.std())
    assert s.ci_low < s.slope < s.ci_high
    assert 0.7 * 1.96 * se < (s.ci_high - s.ci_low) / 2 < 1.3 * 1.96 * se
    assert abs(s.slope - 2) < 4 * se
    assert slope_ci(x, y) == s  # a fixed seed: the same CI


@pytest.mark.parametrize(("x", "y"), [([0.0, 1.0], [0.0, 1.0]), ([0.5, 0.5, 0.5], [0.0, 1.0, 2.0])])
def test_too_few_points_or_one_weight_have_no_slope(x, y):
    with pytest.raises(ValueError, match="a slope needs 3 at 2"):
        slope_ci(x, y)
    assert (
        fig8_slope(
            sorted(set(x)),
            [[(v, 0.0) for v, xi in zip(y, x, strict=True) if xi == w] for w in sorted(set(x))],
        )
        is None
    )


def test_fig8_counts_every_seed_as_a_point():
    s = fig8_slope([0.0, 1.0], [[(0.1, 0.0), (0.3, 0.0)], [(0.5, 0.0), (0.7, 0.0)]])
    assert s.points == 4 and s.slope == pytest.approx(0.4)
