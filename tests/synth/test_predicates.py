"""Predicate synthesis: recovery under label noise, the tie-breaks, determinism, deadlines."""

from __future__ import annotations

import time

import numpy as np
import pytest
from synthgen import random_socnav

from idipsc.analysis.vector import eval_expr
from idipsc.pipeline import compile_file
from idipsc.synth.enumerate import build_features
from idipsc.synth.predicates import synthesize_predicate
from idipsc.synth.render import param_decl


def _truths(ex):
    hp, rv, hv = ex.inputs["human_pos"], ex.inputs["robot_vel"], ex.inputs["human_vel"]
    near = np.hypot(hp[:, 0, 0], hp[:, 0, 1])
    door = np.hypot(ex.inputs["door_pos"][:, 0], ex.inputs["door_pos"][:, 1])
    return {
        "one atom": near < 2.0,
        "conjunction": (near < 2.0) & ((rv[:, 0] - hv[:, 0, 0]) > 0.3),
        "disjunction": (near < 1.0) | (door < 1.2),
        "bool and atom": ~ex.inputs["door_open"] & (door < 1.5),
        "atom or conjunction": (near < 1.0) | (~ex.inputs["door_open"] & (door < 1.5)),
    }


@pytest.fixture(scope="module")
def data():
    train, test = random_socnav(1500, seed=11), random_socnav(1500, seed=12)
    return train, test, build_features(train, depth=2)


@pytest.mark.parametrize("shape", ["one atom", "conjunction", "disjunction", "bool and atom",
                                   "atom or conjunction"])
def test_recovers_a_known_predicate_under_noise(data, shape: str) -> None:
    train, test, fs = data
    truth = _truths(train)[shape]
    noisy = truth ^ (np.random.default_rng(5).random(len(train)) < 0.02)
    res = synthesize_predicate(fs, noisy, ~noisy, train.weight)
    assert not res.timed_out
    values = {p.name: p.default for p in res.params}
    held_out = np.asarray(eval_expr(res.pred, test, values), dtype=bool)
    agree = float((held_out == _truths(test)[shape]).mean())
    assert agree >= 0.98, (shape, res.text, agree)
    assert res.score == pytest.approx(float((train.weight * res.satisfied).sum() / train.weight.sum()))


def test_one_atom_wins_when_one_atom_is_enough(data) -> None:
    train, _, fs = data
    truth = _truths(train)["one atom"]
    res = synthesize_predicate(fs, truth, ~truth, train.weight)
    assert res.score == 1.0
    assert res.text.startswith("norm(human_pos[0]) < ") and len(res.params) == 1
    assert 1.9 < res.params[0].default < 2.1


def test_text_type_checks_and_params_are_fresh(data) -> None:
    train, _, fs = data
    truth = _truths(train)["conjunction"]
    taken = frozenset({"near_human_pos0"})
    res = synthesize_predicate(fs, truth, ~truth, train.weight, param_prefix="near", taken_names=taken)
    assert all(p.name not in taken for p in res.params)
    decls = "".join(param_decl(p.name, p.dim, p.default) + "\n" for p in res.params)
    comp = compile_file("p.asp", text=f"use socnav;\n{decls}from GoAlone {{ to Halt when {res.text}; }}\n")
    assert comp.ok, comp.diagnostics
    assert comp.policy.rules[0].pred == res.pred


@pytest.mark.slow
def test_jobs_do_not_change_the_answer(data) -> None:
    train, _, fs = data
    truth = _truths(train)["disjunction"] ^ (np.arange(len(train)) % 37 == 0)
    one = synthesize_predicate(fs, truth, ~truth, train.weight, jobs=1)
    two = synthesize_predicate(fs, truth, ~truth, train.weight, jobs=2)
    assert (one.text, one.params, one.score) == (two.text, two.params, two.score)


def test_past_deadline_returns_best_so_far_and_says_so(data) -> None:
    train, _, fs = data
    truth = _truths(train)["conjunction"]
    res = synthesize_predicate(fs, truth, ~truth, train.weight, deadline=time.monotonic() - 1.0)
    assert res.timed_out
    assert res.score > 0.5 and res.params  # at least the best single atom


def test_examples_in_neither_set_are_ignored(data) -> None:
    train, _, fs = data
    truth = _truths(train)["one atom"]
    keep = np.arange(len(train)) < 700
    res = synthesize_predicate(fs, truth & keep, ~truth & keep, train.weight)
    assert res.score == 1.0
    assert not res.satisfied[~keep].any()


@pytest.mark.parametrize("shape", ["conjunction", "atom or conjunction"])
def test_one_search_read_at_each_size_is_a_search_of_that_size(data, shape: str) -> None:
    """SizedSearch.best(n), read for n = 1, 2, 3 in turn, gives synthesize_predicate(max_atoms=n): the
    guard's held-out choice of size reads every size from one search per fold. Few examples, so z3's
    joint polish runs too."""
    from idipsc.synth.predicates import SizedSearch

    train, _, _ = data
    small = train.subset(np.arange(250))
    fs = build_features(small, depth=2)
    truth = _truths(small)[shape] ^ (np.random.default_rng(3).random(len(small)) < 0.05)
    with SizedSearch(fs, truth, ~truth, small.weight) as search:
        read = [search.best(n) for n in (1, 2, 3)]
    for n, res in zip((1, 2, 3), read, strict=True):
        alone = synthesize_predicate(fs, truth, ~truth, small.weight, max_atoms=n)
        assert (res.text, [p.default for p in res.params], res.score) == \
            (alone.text, [p.default for p in alone.params], alone.score), n
