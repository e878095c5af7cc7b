"""The interval arithmetic of idipsc.eval.stats against closed forms and published values."""

from __future__ import annotations

import math

import pytest

from idipsc.eval import stats


@pytest.mark.parametrize("t", [-3.0, -0.5, 0.0, 0.7, 2.0, 10.0])
def test_t_cdf_matches_closed_forms(t: float) -> None:
    # df = 1 is the Cauchy distribution; df = 2 has the closed form 1/2 + t / (2 sqrt(2 + t²)).
    assert stats.t_cdf(t, 1) == pytest.approx(0.5 + math.atan(t) / math.pi, abs=1e-12)
    assert stats.t_cdf(t, 2) == pytest.approx(0.5 + t / (2 * math.sqrt(2 + t * t)), abs=1e-12)


@pytest.mark.parametrize(("df", "q"), [(1, 6.313752), (4, 2.131847), (10, 1.812461), (24, 1.710882),
                                       (999, 1.646380)])
def test_t_quantile_matches_tables(df: int, q: float) -> None:
    assert stats.t_quantile(0.95, df) == pytest.approx(q, abs=1e-6)
    assert stats.t_quantile(0.05, df) == pytest.approx(-q, abs=1e-6)


def test_mean_ci_of_a_known_sample() -> None:
    est = stats.mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    # s = sqrt(2.5), se = s / sqrt(5), t(0.95, 4) = 2.131847
    half = 2.131847 * math.sqrt(2.5) / math.sqrt(5)
    assert est.mean == 3.0
    assert est.n == 5
    assert est.low == pytest.approx(3.0 - half, abs=1e-6)
    assert est.high == pytest.approx(3.0 + half, abs=1e-6)


def test_mean_ci_edge_cases() -> None:
    assert stats.mean_ci([]).n == 0
    assert math.isnan(stats.mean_ci([]).mean)
    one = stats.mean_ci([2.5])
    assert (one.mean, one.low, one.high) == (2.5, 2.5, 2.5)
    same = stats.mean_ci([4.0] * 10)
    assert same.low == same.high == 4.0
    assert stats.mean_ci([]).to_dict() == {"mean": None, "low": None, "high": None, "n": 0}


@pytest.mark.parametrize(("k", "n"), [(5, 10), (1, 40), (37, 40), (200, 1000)])
def test_wilson_bounds_are_the_score_equation_roots(k: int, n: int) -> None:
    # Wilson's interval is where the score test is exactly at z: (p − p̂)² = z² p (1 − p) / n.
    est = stats.wilson(k, n)
    p_hat = k / n
    for p in (est.low, est.high):
        assert (p - p_hat) ** 2 == pytest.approx(stats.Z90**2 * p * (1 - p) / n, rel=1e-9)
    assert est.low < p_hat < est.high


def test_wilson_extremes() -> None:
    assert stats.wilson(5, 10).low == pytest.approx(0.269272, abs=1e-6)
    # At 0% and 100% the interval stays inside [0, 1] and does not collapse to a point.
    none = stats.wilson(0, 20)
    assert none.low == 0.0 and 0.05 < none.high < 0.15
    allp = stats.wilson(20, 20)
    assert allp.high == 1.0 and 0.85 < allp.low < 0.95
    with pytest.raises(ValueError):
        stats.wilson(3, 2)


def test_text_forms() -> None:
    assert stats.mean_ci([1.0, 3.0]).text(1).startswith("2.0 ± ")
    assert stats.NO_DATA.text() == "--"
