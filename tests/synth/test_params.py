"""Threshold synthesis: the exact scans against z3 MaxSMT, margins, short thresholds, honest timeouts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from idipsc.synth import params as P


def _score(truth, pos, neg, w) -> float:
    return float((w * ((pos & truth) | (neg & ~truth))).sum())


def _instance(rng, m: int):
    v = np.round(rng.normal(size=m), 1)
    pos = rng.random(m) < 0.4
    neg = ~pos & (rng.random(m) < 0.9)
    w = rng.integers(1, 4, m).astype(float)
    return v, pos, neg, w


@pytest.mark.parametrize("seed", range(12))
def test_single_atom_scan_equals_z3(seed: int) -> None:
    rng = np.random.default_rng(seed)
    v, pos, neg, w = _instance(rng, int(rng.integers(6, 50)))
    if seed % 3 == 0:
        v[:3] = np.nan  # NaN compares false both ways, in the scan and in z3
    fit = P.best_atoms(v[None, :], w * pos, w * neg)
    theta = fit.theta(0)
    truth = P.atom_values(v, fit.op(0), theta)
    assert _score(truth, pos, neg, w) == pytest.approx(fit.score[0])
    z3_best = max(P.single_atom_z3(v, op, pos, neg, w).score for op in ("<", ">"))
    # z3 may also place θ beyond every example (a constant atom), which the scan leaves out on purpose
    constant = max(_score(np.zeros_like(pos), pos, neg, w),
                   _score(~np.isnan(v), pos, neg, w))
    assert max(z3_best, constant) == pytest.approx(max(float(fit.score[0]), constant))
    assert z3_best <= max(float(fit.score[0]), constant) + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_pair_scan_is_exact(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    m = 24
    a, pos, neg, w = _instance(rng, m)
    b = np.round(rng.normal(size=m), 1)
    values = np.stack([a, b])
    for logic in ("&&", "||"):
        masks, _ = P.cut_masks(a, pos, neg)
        _, totals = P.best_partner(masks, logic, P.Presorted.of(values[1:]), pos, neg, w)
        fast = float(totals.max())
        # brute force: every pair of thresholds at the midpoints of each feature's distinct values
        def cuts(x):
            u = np.unique(x)
            return [(op, t) for t in (u[:-1] + u[1:]) / 2 for op in ("<", ">")]
        brute = -1.0
        for (oa, ta), (ob, tb) in itertools.product(cuts(a), cuts(b)):
            ta_, tb_ = P.atom_values(a, oa, ta), P.atom_values(b, ob, tb)
            truth = (ta_ & tb_) if logic == "&&" else (ta_ | tb_)
            brute = max(brute, _score(truth, pos, neg, w))
        assert fast == pytest.approx(brute), logic


def test_threshold_mid_way_and_short() -> None:
    v = np.array([0.1, 0.4, 0.8312, 1.2177, 1.9, 2.5])
    pos = v < 1.0
    fit = P.best_atoms(v[None, :], pos * 1.0, (~pos) * 1.0)
    assert fit.cut(0) == ("<", 0.8312, 1.2177)
    assert fit.theta(0) == 1.0  # the midpoint 1.02445 rounded to the fewest digits inside the gap
    assert P.short_between(0.83, 0.99) == 0.9
    assert P.short_between(1.0, 1.0000001) == pytest.approx(1.00000005)
    assert P.short_between(2.0, float("inf")) > 2.0
    lo = 1.0
    hi = float(np.nextafter(lo, 2.0))
    assert P.threshold_for_cut(lo, hi, ">") == lo and P.threshold_for_cut(lo, hi, "<") == hi


def test_widest_gap_wins_a_tie() -> None:
    # two perfect cuts (between 1 and 1.1, and between 1.1 and 3): the wider gap is chosen
    v = np.array([0.0, 1.0, 1.1, 3.0])
    pos = np.array([True, True, False, False])
    neg = ~pos
    w = np.array([1.0, 1.0, 0.0, 1.0])  # the example at 1.1 does not count
    fit = P.best_atoms(v[None, :], w * pos, w * neg)
    assert fit.cut(0)[1:] == (1.1, 3.0)


def test_shared_parameter_solved_by_z3() -> None:
    # `a < t && b > t` with one shared t: the only general path, checked against brute force
    rng = np.random.default_rng(7)
    a, pos, neg, w = _instance(rng, 40)
    b = np.round(rng.normal(size=40), 1)
    f = P.AndF(P.LinAtom(a, "<", (("t", 1.0),)), P.LinAtom(b, ">", (("t", 1.0),)))
    sol = P.solve_maxsmt(f, pos, neg, w, ("t",))
    assert not sol.timed_out
    grid = np.unique(np.concatenate([a, b]))
    cands = np.concatenate([(grid[:-1] + grid[1:]) / 2, [grid[0] - 1, grid[-1] + 1]])
    brute = max(_score(P.formula_values(f, {"t": float(t)}), pos, neg, w) for t in cands)
    assert sol.score == pytest.approx(brute)
    assert _score(P.formula_values(f, sol.values), pos, neg, w) == pytest.approx(sol.score)


def test_linear_offsets_and_coefficients() -> None:
    lhs = np.array([1.0, 2.0, 3.0, 4.0])
    f = P.LinAtom(lhs, ">", (("a", 2.0),), np.array([0.5, 0.5, 0.5, 0.5]))  # lhs > 2a + 0.5
    pos = np.array([False, False, True, True])
    sol = P.solve_maxsmt(f, pos, ~pos, np.ones(4), ("a",))
    assert sol.score == 4.0
    assert 2.0 < 2 * sol.values["a"] + 0.5 < 3.0


def test_timeout_is_reported_not_scored_zero() -> None:
    rng = np.random.default_rng(1)
    n = 3000
    a, b, c = (rng.normal(size=n) for _ in range(3))
    pos = rng.random(n) < 0.5
    f = P.OrF(P.AndF(P.LinAtom(a, "<", (("x", 1.0),)), P.LinAtom(b, ">", (("y", 1.0),))),
              P.LinAtom(c, ">", (("z", 1.0),)))
    start = {"x": 0.0, "y": 0.0, "z": 0.0}
    sol = P.solve_maxsmt(f, pos, ~pos, np.ones(n), ("x", "y", "z"), timeout=0.001, start=start)
    assert sol.timed_out
    assert sol.values == start
    assert sol.score == _score(P.formula_values(f, start), pos, ~pos, np.ones(n)) > 0


def test_recenter_keeps_every_decision() -> None:
    lhs = np.array([0.0, 1.0, 2.0, 3.0])
    f = P.LinAtom(lhs, ">", (("t", 1.0),))
    out = P.recenter(f, np.ones(4, bool), np.zeros(4, bool), np.ones(4), {"t": 1.0000001})
    assert out["t"] == 1.5


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 40), st.floats(0.0, 0.5))
def test_a_subset_of_the_full_sort_is_the_sort_of_the_subset(seed: int, m: int, nan_share: float) -> None:
    rng = np.random.default_rng(seed)
    values = rng.integers(0, 5, size=(4, m)).astype(np.float64)  # many ties
    values[rng.random((4, m)) < nan_share] = np.nan
    used = rng.random(m) < 0.6
    if used.sum() < 2:
        used[:2] = True
    cut = P.Presorted.of(values).subset(used)
    direct = P.Presorted.of(values[:, used])
    for a, b in zip((cut.order, cut.sv, cut.valid, cut.cut_ok), (direct.order, direct.sv, direct.valid,
                                                                  direct.cut_ok), strict=True):
        np.testing.assert_array_equal(a, b)


def test_no_cut_in_the_outer_edge_of_a_feature() -> None:
    """objective.EDGE_SHARE: values crowd at π; the cut that splits them off is refused, a middle one kept."""
    values = np.array([[0.0, 1.0, 2.0, 3.0, np.pi - 1e-6, np.pi]])
    srt = P.Presorted.of(values)
    assert srt.cut_ok[0].tolist() == [True, True, True, True, False]
    assert not srt.admits(0, np.pi - 1e-7) and srt.admits(0, 1.5)


def test_no_cut_between_values_that_differ_by_rounding_noise() -> None:
    """objective.RESOLUTION_SHARE: a sum that is 0 on some examples and -1.4e-15 on others (float noise) is
    not split there; cuts between values a sensor tells apart are kept."""
    values = np.array([[-2.0, -1.0, -1.4e-15, 0.0, 0.0, 1.0, 2.0]])
    srt = P.Presorted.of(values)
    assert srt.cut_ok[0].tolist() == [True, True, False, False, True, True]
    assert not srt.admits(0, -7e-16) and srt.admits(0, 0.5) and srt.admits(0, -0.5)
    pos = np.array([False, False, True, True, True, False, False])
    fit = P.Presorted.of(values).scan(pos.astype(float), (~pos).astype(float))
    assert fit.score[0] < 7  # -1.4e-15 and 0 cannot be told from each other, so no cut fits all seven


def test_z3_out_of_memory_is_read_as_out_of_budget() -> None:
    """maxsmt.MEMORY_MAX_MB caps z3 for the whole process; past it z3 raises, and `check` answers unknown."""
    import random

    import z3

    from idipsc.synth import maxsmt

    assert z3.get_param("memory_max_size") == str(maxsmt.MEMORY_MAX_MB)
    rng = random.Random(1)
    xs = [z3.Real(f"x{i}") for i in range(60)]
    opt = z3.Optimize()
    for _ in range(3000):
        a, b, c = rng.sample(xs, 3)
        opt.add_soft(a * b + c > rng.random(), 1)
    z3.set_param("memory_max_size", 30)
    try:
        assert maxsmt.check(opt) == z3.unknown
    finally:
        z3.set_param("memory_max_size", maxsmt.MEMORY_MAX_MB)
