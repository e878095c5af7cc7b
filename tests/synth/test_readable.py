"""Readable synthesis output: param names in whole words within 32 characters, thresholds without float noise."""

from __future__ import annotations

import math
import re
from decimal import ROUND_FLOOR, Decimal
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthgen import random_socnav

from idipsc import ir
from idipsc.pipeline import compile_file
from idipsc.synth.enumerate import build_features
from idipsc.synth.predicates import synthesize_predicate
from idipsc.synth.render import (
    MAX_NAME,
    decimal_text_between,
    feature_slug,
    param_name,
    shortest_decimal_between,
)
from idipsc.units import DIMENSIONLESS, LENGTH, TIME

PROPERTY = settings(max_examples=200, deadline=None)
IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

M, MPS = ir.Type("num", LENGTH), ir.Type("num", LENGTH / TIME)
VM, VMPS = ir.Type("vec", LENGTH), ir.Type("vec", LENGTH / TIME)


def _in(name: str, t: ir.Type, index: int | None = None) -> ir.InputRef:
    return ir.InputRef(name, index, t)


def _norm(v: ir.Expr, t: ir.Type) -> ir.Prim:
    return ir.Prim("norm", (v,), t)


HUMAN0, HUMAN1 = _in("human_pos", VM, 0), _in("human_pos", VM, 1)
HUMAN0_VEL, ROBOT_VEL, DOOR = _in("human_vel", VMPS, 0), _in("robot_vel", VMPS), _in("door_pos", VM)


# ---------------------------------------------------------------------------------------------- names


@pytest.mark.parametrize(("feature", "slug"), [
    (_norm(DOOR, M), "door_dist"),
    (ir.Component(HUMAN0, 0, M), "human0_x"),
    (_norm(HUMAN0, M), "human0_dist"),
    (_norm(HUMAN0_VEL, MPS), "human0_speed"),
    (ir.Component(ir.Arith("-", ROBOT_VEL, HUMAN0_VEL, VMPS), 0, MPS), "robot_vel_human0_vel_x"),
    (ir.Component(ir.Arith("-", HUMAN1, HUMAN0, VM), 0, M), "human1_human0_x"),
    (ir.Prim("dist", (HUMAN1, HUMAN0), M), "human1_human0_dist"),
    (ir.Arith("/", _norm(HUMAN0, M), _norm(HUMAN0_VEL, MPS), ir.Type("num", TIME)), "human0_dist_per_human0_speed"),
    (ir.Prim("abs", (ir.Component(DOOR, 1, M),), M), "door_y_abs"),
])
def test_names_say_what_the_feature_reads(feature: ir.Expr, slug: str) -> None:
    assert feature_slug(feature, limit=MAX_NAME) == slug


def test_names_keep_the_transition_while_the_feature_reads_in_full_beside_it() -> None:
    assert param_name("go_alone_halt", _norm(DOOR, M), set()) == "go_alone_halt_door_dist"
    assert param_name("go_alone_halt", _norm(DOOR, M), {"go_alone_halt_door_dist"}) == "go_alone_halt_door_dist_2"
    deep = ir.Prim("dot", (ir.Arith("+", HUMAN0, DOOR, VM), ir.Arith("-", HUMAN1, _in("human_pos", VM, 2), VM)),
                   ir.Type("num", LENGTH**2))
    assert param_name("go_alone_halt", deep, set()) == "human0_door_human1_human2_dot"  # the feature first
    assert feature_slug(deep) == "human0_door_human1_dot"  # 24 characters: the last input goes


def _features() -> list[ir.Expr]:
    fs = build_features(random_socnav(200, seed=3), depth=3)
    return list(fs.exprs)


FEATURES = _features()
PREFIXES = ["go_alone_halt", "halt_go_alone", "follow_pass", "goalone", "p", "",
            "go_alone_follow_slowly_fast"]


def _words_of(feature: ir.Expr) -> set[str]:
    return set(feature_slug(feature, limit=10**6).split("_"))


def _check_whole_words(name: str, prefix: str, feature: ir.Expr) -> None:
    assert IDENT.fullmatch(name) and len(name) <= MAX_NAME, name
    rest = name.removeprefix(prefix + "_") if prefix and name.startswith(prefix + "_") else name
    words = rest.split("_")
    if len(words) > 1 and words[-1].isdigit() and words[-1] not in _words_of(feature):
        words.pop()  # fresh_name's `_2`
    assert set(words) <= _words_of(feature), (name, feature_slug(feature, limit=10**6))


@PROPERTY
@given(st.lists(st.sampled_from(FEATURES), min_size=1, max_size=12), st.sampled_from(PREFIXES))
def test_names_are_whole_words_bounded_unique_and_stable(features: list[ir.Expr], prefix: str) -> None:
    taken: set[str] = set()
    for f in features:
        name = param_name(prefix, f, taken)
        assert name not in taken
        assert name == param_name(prefix, f, set(taken))  # deterministic
        _check_whole_words(name, prefix, f)
        taken.add(name)


WORD = st.from_regex(r"[a-z][a-z0-9]{0,7}", fullmatch=True).filter(lambda w: w != "pos")


@st.composite
def features(draw: st.DrawFn, depth: int = 4) -> ir.Expr:
    """Made-up inputs with long names under deep operations (shapes enumeration never makes)."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        name = "_".join(draw(st.lists(WORD, min_size=1, max_size=3)))
        index = draw(st.one_of(st.none(), st.integers(0, 12)))
        return ir.InputRef(name, index, VM)
    kind = draw(st.sampled_from(["dist", "norm", "x", "minus", "div", "angle_diff", "abs"]))
    a, b = draw(features(depth - 1)), draw(features(depth - 1))
    if kind in ("dist", "angle_diff"):
        return ir.Prim(kind, (a, b), M)
    if kind in ("norm", "abs"):
        return ir.Prim(kind, (a,), M)
    if kind == "x":
        return ir.Component(a, 0, M)
    if kind == "div":
        return ir.Arith("/", a, b, ir.Type("num", DIMENSIONLESS))
    return ir.Arith("-", a, b, VM)


@settings(max_examples=60, deadline=None)  # drawing deep features is slow
@given(st.lists(features(), min_size=1, max_size=6), st.sampled_from(PREFIXES))
def test_deep_features_with_long_input_names_still_read_in_whole_words(feats: list[ir.Expr], prefix: str) -> None:
    taken: set[str] = set()
    for f in feats:
        name = param_name(prefix, f, taken)
        assert name not in taken
        _check_whole_words(name, prefix, f)
        taken.add(name)
        slug = feature_slug(f)
        assert len(slug) <= 24 and set(slug.split("_")) <= _words_of(f)
        outer = "x" if isinstance(f, ir.Component) else {"norm": "dist"}.get(f.name, f.name) \
            if isinstance(f, ir.Prim) else None
        first = feature_slug(f, limit=10**6).split("_")[0]
        if outer is not None and len(f"{first}_{outer}") <= 16:  # the kind of quantity stays, last
            assert name.endswith("_" + outer) or re.search(rf"_{outer}_\d+$", name), name


def test_synthesized_params_are_named_and_printed_readably() -> None:
    train = random_socnav(600, seed=21)
    fs = build_features(train, depth=2)
    hp = train.inputs["human_pos"]
    truth = np.hypot(hp[:, 0, 0], hp[:, 0, 1]) < 2.0
    res = synthesize_predicate(fs, truth, ~truth, train.weight, param_prefix="go_alone_halt")
    assert [p.name for p in res.params] == ["go_alone_halt_human0_dist"]
    assert res.text == "norm(human_pos[0]) < go_alone_halt_human0_dist"
    comp = compile_file("p.asp", text="use socnav;\nparam go_alone_halt_human0_dist: m = 2 m;\n"
                                      f"from GoAlone {{ to Halt when {res.text}; }}\n")
    assert comp.ok, comp.diagnostics


# ---------------------------------------------------------------------------------------------- decimals


def _digits(x: float) -> int:
    """Significant digits of repr(x)."""
    mantissa = repr(abs(x)).split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return max(1, len(mantissa))


def _shorter_exists(lo: float, hi: float, digits: int) -> bool:
    """Whether a decimal of at most `digits` significant digits reads as a double strictly inside (lo, hi),
    for 0 <= lo: walk up from lo by the grid of that many digits (independent of the code under test)."""
    x = Decimal(lo)
    while True:
        e = x.adjusted() if x > 0 else Decimal(hi).adjusted() - 2
        step = Decimal(1).scaleb(e - digits + 1)
        x = x.quantize(step, rounding=ROUND_FLOOR) + step if x >= step else step
        if float(x) > lo:
            return float(x) < hi
        # rounds back onto lo: the next grid point


FINITE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)


@PROPERTY
@given(FINITE, FINITE)
def test_shortest_decimal_is_strictly_inside_round_trips_and_is_no_longer_than_needed(a: float, b: float) -> None:
    lo, hi = min(a, b), max(a, b)
    if not math.nextafter(lo, math.inf) < hi:
        with pytest.raises(ValueError):
            shortest_decimal_between(lo, hi)
        return
    x = shortest_decimal_between(lo, hi)
    assert lo < x < hi
    assert float(repr(x)) == x
    if lo < 0.0 < hi:
        assert x == 0.0
        return
    pos_lo, pos_hi = (lo, hi) if lo >= 0 else (-hi, -lo)
    n = _digits(x)
    assert n == 1 or not _shorter_exists(pos_lo, pos_hi, n - 1), (lo, hi, x)


@pytest.mark.parametrize(("lo", "hi", "want"), [
    (1.999, 2.001, 2.0),
    (1.9999999999999998, 2.000000000000001, 2.0),  # noise either side of 2: the gap allows 2
    (1.01, 1.99, 1.5),  # one digit does not fit, two do: the one nearest the middle
    (0.9, 1.02, 1.0),
    (95.0, 130.0, 100.0),
    (-3.46, -3.2, -3.3),
    (-1.0, 2.0, 0.0),
    (5.0, math.inf, 10.0),  # open-ended: the other end's magnitude past it, as params.short_between
    (-math.inf, math.inf, 0.0),
    (2.0, 2.0000000000000018, 2.000000000000001),  # the only doubles between: as long as needed
])
def test_shortest_decimal_examples(lo: float, hi: float, want: float) -> None:
    assert shortest_decimal_between(lo, hi) == want


def test_shortest_decimal_refuses_an_empty_gap() -> None:
    with pytest.raises(ValueError):
        shortest_decimal_between(1.0, math.nextafter(1.0, 2.0))
    with pytest.raises(ValueError):
        shortest_decimal_between(math.nan, 1.0)


CM, DEG = Fraction(1, 100), Fraction(math.pi) / 180


def test_text_in_the_params_own_unit() -> None:
    """0.07 m / (1/100) is 7.000000000000001 as a double; the text in cm is 7.0, which reads back inside."""
    assert repr(0.07 / 0.01) == "7.000000000000001"
    assert decimal_text_between(0.0699, 0.0701, CM) == "7.0"
    assert decimal_text_between(1.5e20, 1.6e20, CM) == "1.55e+22"
    assert decimal_text_between(0.5, 0.6, DEG) == "30.0"
    assert decimal_text_between(1e-7, 3e-7) == "2e-07" == repr(2e-07)


@PROPERTY
@given(st.floats(min_value=-1e6, max_value=1e6), st.floats(min_value=1e-9, max_value=1e3),
       st.sampled_from([CM, Fraction(1000), Fraction(60), DEG, Fraction(1, 1000)]))
def test_text_in_a_unit_reads_back_inside_and_in_repr_shape(lo: float, width: float, scale: Fraction) -> None:
    hi = lo + width * max(1.0, abs(lo))
    text = decimal_text_between(lo, hi, scale)
    assert lo < float(Fraction(text) * scale) < hi  # what the compiler makes of `text` in that unit
    assert repr(float(text)) == text  # short, and shaped like every other printed literal


@PROPERTY
@given(st.floats(min_value=0.0, max_value=1e9), st.integers(1, 16), st.integers(1, 9), st.booleans())
def test_narrow_gaps_take_just_the_digits_they_need(lo: float, width_digits: int, lead: int, neg: bool) -> None:
    hi = lo + lead * 10.0 ** -width_digits * max(1.0, lo)
    if not math.nextafter(lo, math.inf) < hi:
        return
    if neg:
        lo, hi = -hi, -lo
    x = shortest_decimal_between(lo, hi)
    assert lo < x < hi and float(repr(x)) == x
    n = _digits(x)
    assert n == 1 or not _shorter_exists(*((lo, hi) if lo >= 0 else (-hi, -lo)), n - 1), (lo, hi, x)
