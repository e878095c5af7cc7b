"""Feature enumeration: dimension-correct IR, the interpreter's exact values, pruning, features files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from synthgen import random_socnav

from idipsc import interp, ir
from idipsc.pipeline import compile_file
from idipsc.synth.enumerate import (
    FeatureSpec,
    FeatureSpecError,
    build_features,
    load_feature_spec,
)
from idipsc.synth.params import Presorted
from idipsc.synth.render import literal, render, unit_token


@pytest.fixture(scope="module")
def examples():
    return random_socnav(300, seed=3)


@pytest.fixture(scope="module")
def fs(examples):
    return build_features(examples, depth=2)


def test_values_are_the_interpreters(examples, fs) -> None:
    rows = np.random.default_rng(0).choice(len(examples), 12, replace=False)
    for k, expr in enumerate(fs.exprs):
        for i in rows:
            want = interp.evaluate(expr, examples.state(int(i)), {})
            got = fs.values[k, i]
            assert (math.isnan(want) and math.isnan(got)) or want == got, (render(expr), i, want, got)


def test_features_type_check_and_round_trip(fs) -> None:
    # one program with a `to` line per feature: each re-parses to the very same IR
    exprs = fs.exprs[::3]
    params = "".join(f"param t{k}: {unit_token(e.type.dim) or 1} = {literal(0.5, e.type.dim)};\n"
                     for k, e in enumerate(exprs))
    lines = "".join(f"    to Halt when {render(e)} < t{k};\n" for k, e in enumerate(exprs))
    comp = compile_file("features.asp", text=f"use socnav;\n{params}from GoAlone {{\n{lines}}}\n")
    assert comp.ok, [d.message for d in comp.diagnostics if d.is_error][:5]
    for expr, rule in zip(exprs, comp.policy.rules, strict=True):
        assert expr.type.kind == "num"
        assert isinstance(rule.pred, ir.Compare) and rule.pred.left == expr


def test_pruning_leaves_no_two_features_with_the_same_order(fs) -> None:
    ranks = set()
    for row in fs.values:
        _, inv = np.unique(row, return_inverse=True)
        key = inv.tobytes()
        assert key not in ranks
        ranks.add(key)
        assert np.unique(row[~np.isnan(row)]).size >= 2  # no constant features
    assert fs.enumerated == len(fs) + fs.pruned
    assert fs.pruned > 0


def test_depth_grows_and_is_deterministic(examples) -> None:
    small = examples.subset(np.arange(80))
    sizes = [len(build_features(small, depth=d)) for d in range(4)]
    assert sizes == sorted(sizes) and sizes[0] < sizes[1] < sizes[2] < sizes[3]
    a, b = build_features(examples, depth=2), build_features(examples, depth=2)
    assert a.exprs == b.exprs and np.array_equal(a.values, b.values, equal_nan=True)
    assert list(a.depths) == sorted(a.depths)  # shallower first: the tie-break order


def test_bool_atoms_and_their_negations(fs) -> None:
    texts = [render(b.expr) for b in fs.bools]
    assert "door_open" in texts and "!door_open" in texts and "!human_present[2]" in texts
    for b in fs.bools:
        assert b.values.dtype == np.bool_


def test_features_file_restricts_inputs_and_operators(examples, tmp_path) -> None:
    path = tmp_path / "f.toml"
    path.write_text('inputs = ["human_pos[0]", "robot_vel", "door_open"]\nops = ["norm", "x", "v-"]\n')
    spec = load_feature_spec(path)
    fs = build_features(examples, depth=2, restrict=spec)
    texts = {render(e) for e in fs.exprs}
    assert "norm(human_pos[0])" in texts and "human_pos[0].x" in texts and "robot_vel.x" in texts
    assert all("human_pos[1]" not in t and "angle" not in t and "dist" not in t for t in texts)
    assert [render(b.expr) for b in fs.bools] == ["door_open", "!door_open"]
    with pytest.raises(FeatureSpecError):
        load_feature_spec(path, text='ops = ["warp"]\n')
    with pytest.raises(FeatureSpecError):
        build_features(examples, restrict=FeatureSpec(inputs=("nose",)))
    with pytest.raises(FeatureSpecError):
        build_features(examples, restrict=FeatureSpec(inputs=("human_pos[7]",)))


def test_the_bundled_door_features_file_builds_door_and_nearest_human_features(examples) -> None:
    path = Path(__file__).resolve().parents[2] / "examples" / "door.features.toml"
    fs = build_features(examples, depth=2, restrict=load_feature_spec(path))
    texts = {render(e) for e in fs.exprs}
    assert {"door_pos.x", "norm(door_pos)", "norm(human_pos[0])", "human_vel[0].x", "robot_vel.x"} <= texts
    assert all("human_pos[1]" not in t and "human_vel[2]" not in t and "goal" not in t for t in texts)
    assert [render(b.expr) for b in fs.bools] == ["door_open", "!door_open"]


def test_angle_of_a_vector_that_is_sometimes_zero_is_left_out(examples, fs) -> None:
    # absent humans stand still: human_vel[2] is exactly zero on some examples
    assert (examples.inputs["human_vel"][:, 2] == 0).all(axis=1).any()
    assert "angle(human_vel[2])" not in {render(e) for e in fs.exprs}
    assert "angle(human_pos[0])" in {render(e) for e in fs.exprs}


def test_presorted_rows_match_the_features(fs) -> None:
    srt = Presorted.of(fs.values)
    assert np.array_equal(np.take_along_axis(fs.values, srt.order, axis=1), srt.sv, equal_nan=True)


def test_render_units_and_precedence() -> None:
    from idipsc.units import Dim

    assert unit_token(Dim.of(L=1, T=-1)) == "m/s"
    assert unit_token(Dim.of(T=-1)) == "s^-1"
    assert unit_token(Dim.of(L=2)) == "m^2"
    assert unit_token(Dim.of(L=1, M=1, T=-2)) == "m*kg/s^2"
    assert literal(-0.5, Dim.of(L=1, T=-1)) == "-0.5 m/s" and literal(2.0, Dim()) == "2.0"
    text = ("use socnav;\nparam r: s^-1 = 2 s^-1;\nfrom GoAlone {\n"
            "    to Halt when (-human_pos[1]).x - (goal.x - target.x) > 1 m && !(door_open || !human_present[0])"
            " || norm(robot_vel) / norm(goal) > r;\n}\n")
    comp = compile_file("r.asp", text=text)
    assert comp.ok, comp.diagnostics
    pred = comp.policy.rules[0].pred
    again = compile_file("r.asp", text=text.replace(text[text.index("when ") + 5:text.rindex(";")], render(pred)))
    assert again.ok and again.policy.rules[0].pred == pred
    assert render(pred).count("(") == text[text.index("when "):].count("(")  # no extra parentheses
