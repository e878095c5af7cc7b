"""SRTR: partial evaluation, the single-atom scan against z3, minimal change, placement and timeouts."""

from __future__ import annotations

import numpy as np
import pytest
from repair_helpers import label, random_states

from idipsc.pipeline import compile_file
from idipsc.synth import maxsmt, partial, srtr

ONE_ATOM = "use socnav;\nparam near: m = {near} m;\nfrom GoAlone {{\n  to Follow when norm(human_pos[0]) <= near;\n}}\n"
TWO = (
    "use socnav;\nparam near: m = {near} m;\nparam stop: m = {stop} m;\nfrom GoAlone {{\n"
    "  to Follow when norm(human_pos[0]) <= near && norm(door_pos) > stop;\n}}\n"
)


def _policy(text: str):  # type: ignore[no-untyped-def]
    comp = compile_file("t.asp", text=text)
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    return comp.policy


def _target(policy, ex, free):  # type: ignore[no-untyped-def]
    rule = policy.rules[0]
    pos = ex.next == ex.domain.actions.index(rule.target)
    form = partial.partial_eval(rule.pred, ex, free, policy.default_params())
    return srtr.Target(form, pos & (ex.prev == 0), ~pos & (ex.prev == 0), ex.weight)


def test_partial_form_matches_the_vectorized_predicate() -> None:
    pol = _policy(TWO.format(near=1.5, stop=2.0))
    ex = label(pol, random_states(300, 3), "GoAlone")
    form = partial.partial_eval(pol.rules[0].pred, ex, ["near", "stop"], pol.default_params())
    assert len(partial.atoms(form)) == 2
    from idipsc.analysis import vector

    for near, stop in ((1.0, 0.5), (2.5, 3.0), (1.5, 2.0)):
        want = vector.eval_expr(pol.rules[0].pred, ex, {"near": near, "stop": stop})
        assert np.array_equal(partial.holds(form, {"near": near, "stop": stop}), want)


def test_nonlinear_parameter_use_is_refused() -> None:
    pol = _policy("use socnav;\nparam a: m = 1.0 m;\nfrom GoAlone {\n  to Follow when sq(a) < sq(norm(goal));\n}\n")
    ex = label(pol, random_states(20, 1), "GoAlone")
    with pytest.raises(partial.NotLinear):
        partial.partial_eval(pol.rules[0].pred, ex, ["a"], pol.default_params())


def test_one_wrong_threshold_gets_the_minimal_change_mid_way() -> None:
    truth = _policy(ONE_ATOM.format(near=1.37))
    ex = label(truth, random_states(500, 1), "GoAlone")
    start = _policy(ONE_ATOM.format(near=2.0))
    t = _target(start, ex, ["near"])
    res = srtr.optimize([t], {"near": 2.0}, ["near"], {"near": 2.0}, timeout_s=10)
    assert res.method == "scan" and res.after == 1.0 and res.before < 1.0
    d = np.sort(np.linalg.norm(ex.inputs["human_pos"][:, 0], axis=1))
    lo, hi = d[d < 1.37].max(), d[d > 1.37].min()
    assert lo < res.values["near"] < hi
    assert res.texts["near"] == "1.37"  # the midpoint of (1.3647, 1.3706), shortened


@pytest.mark.parametrize("seed", range(8))
def test_scan_agrees_with_z3_on_noisy_instances(seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = _policy(ONE_ATOM.format(near=round(float(rng.uniform(1, 4)), 2)))
    ex = label(truth, random_states(80, 100 + seed), "GoAlone")
    flip = rng.uniform(size=len(ex)) < 0.1  # label noise: no threshold satisfies everything
    ex.next[flip] = np.where(ex.next[flip] == 0, 2, 0)
    start = float(rng.uniform(0.5, 5))
    t = _target(_policy(ONE_ATOM.format(near=start)), ex, ["near"])
    fast = srtr.optimize([t], {"near": start}, ["near"], {"near": start}, timeout_s=20, fast=True)
    slow = srtr.optimize([t], {"near": start}, ["near"], {"near": start}, timeout_s=20, fast=False)
    assert slow.method == "z3" and slow.status == "optimal"
    assert fast.after == pytest.approx(slow.after, abs=1e-12)
    assert fast.texts == slow.texts  # same optimal cell nearest the start, same placement


def test_already_optimal_threshold_is_left_alone() -> None:
    truth = _policy(ONE_ATOM.format(near=1.37))
    ex = label(truth, random_states(200, 5), "GoAlone")
    d = np.sort(np.linalg.norm(ex.inputs["human_pos"][:, 0], axis=1))
    inside = float(d[d > 1.37].min()) - 1e-4
    t = _target(_policy(ONE_ATOM.format(near=inside)), ex, ["near"])
    res = srtr.optimize([t], {"near": inside}, ["near"], {"near": inside})
    assert res.changed == () and res.after == res.before == 1.0


def test_two_parameters_by_z3_deterministically() -> None:
    truth = _policy(TWO.format(near=1.6, stop=2.5))
    ex = label(truth, random_states(400, 7), "GoAlone")
    start = _policy(TWO.format(near=2.2, stop=1.0))
    t = _target(start, ex, ["near", "stop"])
    args = ([t], {"near": 2.2, "stop": 1.0}, ["near", "stop"], {"near": 2.2, "stop": 1.0})
    a = srtr.optimize(*args, timeout_s=30)
    b = srtr.optimize(*args, timeout_s=30)
    assert a.method == "z3" and a.after == 1.0 and a.changed == ("near", "stop")
    assert a.values == b.values and a.texts == b.texts
    assert abs(a.values["near"] - 1.6) < 0.1 and abs(a.values["stop"] - 2.5) < 0.15


def test_lexicographic_maxsmt_prefers_satisfaction_then_least_change() -> None:
    # x - θ > 0 wanted for x in 6..10 and not for 1..5: θ ∈ [5, 6); from 8 the least change is just below 6.
    soft = []
    for x in range(1, 11):
        a = maxsmt.Atom((("th", -1.0),), float(x), ">", 1e-6)
        soft.append(maxsmt.Soft(a if x > 5 else maxsmt.Not(a), 1.0))
    sol = maxsmt.solve(maxsmt.Problem((maxsmt.Var("th", 8.0, 8.0),), tuple(soft)), timeout_s=10)
    assert sol.status == "optimal"
    assert 5.999 < sol.values["th"] < 6.0
    low = maxsmt.solve(maxsmt.Problem((maxsmt.Var("th", 0.0, 1.0),), tuple(soft)), timeout_s=10)
    assert low.values["th"] == 5.0  # `x > θ` false at x = 5 needs θ >= 5: closed, no margin needed


def test_a_timeout_is_reported_not_scored_zero() -> None:
    rng = np.random.default_rng(0)
    soft = []
    for _ in range(600):  # many random conflicting two-parameter constraints: more than 1 ms of solving
        a1 = maxsmt.Atom((("a", float(rng.normal())), ("b", float(rng.normal()))), float(rng.normal()), ">", 1e-6)
        a2 = maxsmt.Atom((("a", float(rng.normal())), ("c", float(rng.normal()))), float(rng.normal()), "<", 1e-6)
        soft.append(maxsmt.Soft(maxsmt.Or((a1, a2)) if rng.uniform() < 0.5 else maxsmt.Not(a1), 1.0))
    vars_ = tuple(maxsmt.Var(n, 1.0, 1.0) for n in "abc")
    sol = maxsmt.solve(maxsmt.Problem(vars_, tuple(soft)), timeout_s=0.01)
    again = maxsmt.solve(maxsmt.Problem(vars_, tuple(soft)), timeout_s=0.01)
    assert sol.status == again.status == "timeout"
    assert set(sol.values) == {"a", "b", "c"} and all(np.isfinite(v) for v in sol.values.values())
    assert sol.values == again.values  # the budget is z3's resource count, not the wall clock


@pytest.mark.parametrize("seed", range(4))
def test_one_parameter_scan_of_a_compound_predicate_agrees_with_z3(seed: int) -> None:
    rng = np.random.default_rng(50 + seed)
    text = (
        "use socnav;\nparam near: m = {near} m;\nfrom GoAlone {{\n"
        "  to Follow when norm(human_pos[0]) <= near && door_open || norm(door_pos) < near - 1.0 m;\n}}\n"
    )
    truth = _policy(text.format(near=round(float(rng.uniform(1.5, 3)), 2)))
    ex = label(truth, random_states(60, 200 + seed), "GoAlone")
    flip = rng.uniform(size=len(ex)) < 0.1
    ex.next[flip] = np.where(ex.next[flip] == 0, 2, 0)
    start = float(rng.uniform(0.5, 5))
    t = _target(_policy(text.format(near=start)), ex, ["near"])
    fast = srtr.optimize([t], {"near": start}, ["near"], {"near": start}, timeout_s=20, fast=True)
    slow = srtr.optimize([t], {"near": start}, ["near"], {"near": start}, timeout_s=20, fast=False)
    assert fast.method in ("scan", "none") and slow.method in ("z3", "none")
    assert fast.after == pytest.approx(slow.after, abs=1e-12)
    assert fast.texts == slow.texts


@pytest.mark.parametrize("seed", range(4))
def test_a_param_shared_by_two_lines_scans_like_z3(seed: int) -> None:
    rng = np.random.default_rng(70 + seed)
    text = (
        "use socnav;\nparam near: m = {near} m;\n"
        "from GoAlone {{\n  to Follow when norm(human_pos[0]) <= near;\n}}\n"
        "from Follow {{\n  to GoAlone when norm(human_pos[0]) > near;\n}}\n"
    )
    truth = _policy(text.format(near=round(float(rng.uniform(1.5, 3)), 2)))
    ex = label(truth, random_states(80, 300 + seed), ["GoAlone", "Follow"])
    flip = rng.uniform(size=len(ex)) < 0.1
    ex.next[flip] = np.where(ex.next[flip] == ex.prev[flip], 2 - ex.prev[flip], ex.prev[flip])
    start = float(rng.uniform(0.5, 5))
    pol = _policy(text.format(near=start))
    targets = []
    for rule in pol.rules:
        src, tgt = ex.domain.actions.index(rule.source), ex.domain.actions.index(rule.target)
        form = partial.partial_eval(rule.pred, ex, ["near"], pol.default_params())
        reach = ex.prev == src
        targets.append(srtr.Target(form, reach & (ex.next == tgt), reach & (ex.next != tgt), ex.weight))
    args = (targets, {"near": start}, ["near"], {"near": start})
    fast = srtr.optimize(*args, timeout_s=20, fast=True)
    slow = srtr.optimize(*args, timeout_s=20, fast=False)
    assert fast.after == pytest.approx(slow.after, abs=1e-12)
    assert fast.texts == slow.texts


def test_srtr_out_of_budget_says_so_and_never_gets_worse() -> None:
    truth = _policy(TWO.format(near=1.6, stop=2.5))
    ex = label(truth, random_states(400, 7), "GoAlone")
    t = _target(_policy(TWO.format(near=2.2, stop=1.0)), ex, ["near", "stop"])
    start = {"near": 2.2, "stop": 1.0}
    res = srtr.optimize([t], start, ["near", "stop"], start, timeout_s=1e-5, fast=False)  # z3 whatever the size
    assert res.status == "timeout"
    assert res.after >= res.before  # z3's partial model, or the start where that model is worse


def test_a_problem_past_z3s_budget_goes_to_coordinate_descent_without_z3() -> None:
    truth = _policy(TWO.format(near=1.37, stop=2.5))
    ex = label(truth, random_states(2000, 5), "GoAlone")
    start = _policy(TWO.format(near=2.0, stop=1.0))
    t = _target(start, ex, ["near", "stop"])
    theta0, scales = {"near": 2.0, "stop": 1.0}, {"near": 2.0, "stop": 1.0}
    soft = len(srtr._problem([t], theta0, ["near", "stop"], scales).soft)
    budget = soft / srtr.Z3_SOFT_PER_SECOND / 2  # half the seconds this many clauses need
    res = srtr.optimize([t], theta0, ["near", "stop"], scales, timeout_s=budget)
    assert (res.method, res.status) == ("scan", "local")
    assert res.after > res.before
    want = srtr._coordinate_descent([t], theta0, ["near", "stop"])
    assert res.after == srtr.satisfied([t], want)
    # with the budget it needs, z3 is asked
    assert srtr.optimize([t], theta0, ["near", "stop"], scales, timeout_s=2 * budget).method == "z3"
