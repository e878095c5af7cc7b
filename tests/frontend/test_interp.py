"""The reference interpreter on hand-computed cases: every operator and primitive, IEEE corner cases, and
the transition semantics (first match wins, stay when nothing holds, blocks for several sources)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import pytest

from idipsc import ir
from idipsc.interp import Value, evaluate, explain, step
from idipsc.pipeline import compile_file

DOMAIN = """
domain calc;
action A, B, C, D;
input x: num[m];
input y: num[m];
input z: num[m];
input k: num;
input t: num[rad];
input u: num[rad];
input v: vec[m];
input w: vec[m];
input b: bool;
input c: bool;
input h[3]: num[m];
param p: m = 50 cm;
"""
STATE: dict[str, object] = {"x": 2.0, "y": 0.5, "z": 0.0, "k": -1.0, "t": math.pi / 2, "u": 0.0,
                            "v": (3.0, 4.0), "w": (1.0, -2.0), "b": True, "c": False, "h": [1.0, 2.0, 3.0]}


def _policy(rules: str, extra: str = "") -> ir.Policy:
    comp = compile_file("calc.asp", DOMAIN + extra + rules)
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    return comp.policy


def value(expr: str, state: Mapping[str, object] = STATE, params: Mapping[str, float] | None = None) -> Value:
    """The value of a numeric or bool expression (a `==` with itself keeps it well typed)."""
    pred = _policy(f"from A {{ to B when ({expr}) == ({expr}); }}\n").rules[0].pred
    assert isinstance(pred, ir.Compare)
    return evaluate(pred.left, state, {"p": 0.5, **(params or {})})


def vec_value(expr: str, state: Mapping[str, object] = STATE) -> tuple[float, float]:
    pred = _policy(f"from A {{ to B when ({expr}).x == ({expr}).y; }}\n").rules[0].pred
    assert isinstance(pred, ir.Compare)
    x, y = evaluate(pred.left, state, {"p": 0.5}), evaluate(pred.right, state, {"p": 0.5})
    assert isinstance(x, float) and isinstance(y, float)
    return (x, y)


def holds(pred: str, state: Mapping[str, object] = STATE) -> bool:
    rule = _policy(f"from A {{ to B when {pred}; }}\n").rules[0]
    return bool(evaluate(rule.pred, state, {"p": 0.5}))


def same(a: object, b: float) -> bool:
    return isinstance(a, float) and (a == b or (math.isnan(a) and math.isnan(b)))


@pytest.mark.parametrize(("expr", "expected"), [
    ("x + y", 2.5), ("x - y", 1.5), ("x * y", 1.0), ("x / y", 4.0), ("-x", -2.0), ("- -x", 2.0),
    ("x + y * 2", 3.0), ("(x + y) * x", 5.0), ("x - y - y", 1.0), ("x / y / x", 2.0),
    ("x ^ 2", 4.0), ("x ^ -1", 0.5), ("x ^ (1/2)", math.sqrt(2.0)), ("x ^ 0", 1.0), ("-x ^ 2", 4.0),
    ("x + 30 cm", 2.3), ("x * 2", 4.0), ("h[0] + h[2]", 4.0), ("p", 0.5), ("x + p", 2.5),
    ("v.x", 3.0), ("v.y", 4.0), ("(v + w).y", 2.0), ("vec(x, y).y", 0.5),
])
def test_arithmetic(expr: str, expected: float) -> None:
    assert value(expr) == pytest.approx(expected, rel=1e-15, abs=0)


@pytest.mark.parametrize(("expr", "expected"), [
    ("x / z", math.inf),            # x / 0 is +inf
    ("-x / z", -math.inf),
    ("z / z", math.nan),            # 0 / 0 is NaN
    ("x / -z", -math.inf),          # dividing by -0.0 flips the sign
    ("sqrt(k)", math.nan),          # sqrt(-1) is NaN
    ("sqrt(z)", 0.0),
    ("k ^ (1/2)", math.nan),        # pow of a negative base with a fractional exponent
    ("k ^ 3", -1.0),
    ("z ^ -1", math.inf),           # 0 ^ -1 is a pole: +inf
    ("-z ^ -1", -math.inf),         # -0.0 ^ -1 (an odd power) keeps the sign
    ("z ^ -2", math.inf),
    ("(x / z) - (x / z)", math.nan),
    ("min(x / z * 1 m, y)", 0.5),
    ("sin(x / z)", math.nan),       # sin and cos of an infinity are NaN
    ("cos(z / z)", math.nan),
    ("angle_diff(x / z * 1 rad, u)", math.nan),
])
def test_ieee_cases(expr: str, expected: float) -> None:
    assert same(value(expr), expected), value(expr)


def test_min_max_with_nan_follow_their_formula() -> None:
    """min(a, b) is `a if a <= b else b`: a NaN first gives b, a NaN second gives the NaN (as in C)."""
    assert value("min(z / z * 1 m, y)") == 0.5
    assert same(value("min(y, z / z * 1 m)"), math.nan)
    assert value("max(z / z * 1 m, y)") == 0.5
    assert same(value("max(y, z / z * 1 m)"), math.nan)


@pytest.mark.parametrize(("expr", "expected"), [
    ("abs(-x)", 2.0), ("abs(x)", 2.0), ("sq(-x)", 4.0), ("sqrt(x * x)", 2.0),
    ("min(x, y)", 0.5), ("max(x, y)", 2.0), ("min(y, x)", 0.5), ("max(-x, -y)", -0.5),
    ("norm(v)", 5.0), ("norm(w)", math.sqrt(5.0)), ("dist(v, w)", math.sqrt(4 + 36)),
    ("dot(v, w)", 3.0 - 8.0), ("cross(v, w)", 3.0 * -2.0 - 4.0 * 1.0), ("cross(w, v)", 10.0),
    ("angle(v)", math.atan2(4.0, 3.0)), ("angle(vec(0 m, 1 m))", math.pi / 2),
    ("angle(vec(-1 m, 0 m))", math.pi),
    ("sin(t)", 1.0), ("cos(u)", 1.0), ("sin(30 deg)", math.sin(math.pi / 6)), ("cos(k)", math.cos(-1.0)),
    ("sin(2)", math.sin(2.0)),      # sin and cos take a dimensionless argument too
])
def test_primitives(expr: str, expected: float) -> None:
    assert value(expr) == pytest.approx(expected, rel=1e-15, abs=1e-300)


@pytest.mark.parametrize(("a", "b", "expected"), [
    ("90 deg", "0 rad", math.pi / 2),
    ("270 deg", "0 rad", -math.pi / 2),    # wraps into (-pi, pi]
    ("180 deg", "0 rad", math.pi),          # pi itself is kept
    ("-180 deg", "0 rad", math.pi),         # -pi maps to pi: the interval is open below
    ("0 rad", "180 deg", math.pi),
    ("170 deg", "-170 deg", math.radians(-20)),
    ("-170 deg", "170 deg", math.radians(20)),
    ("720 deg", "0 rad", 0.0),
    ("3 rad", "-3 rad", 6 - 2 * math.pi),
])
def test_angle_diff_wraps(a: str, b: str, expected: float) -> None:
    got = value(f"angle_diff({a}, {b})")
    assert isinstance(got, float)
    assert -math.pi < got <= math.pi
    assert got == pytest.approx(expected, abs=1e-12)


def test_angle_diff_formula_is_exact() -> None:
    """d - 2π·ceil((d - π) / 2π), operation for operation, so every backend gets the same double."""
    for d in (-7.5, -math.pi, -1e-300, 0.0, 1.0, math.pi, 3.2, 10.0, 1e6):
        expected = d - 2 * math.pi * math.ceil((d - math.pi) / (2 * math.pi))
        assert value("angle_diff(t, u)", {**STATE, "t": d, "u": 0.0}) == expected


@pytest.mark.parametrize(("expr", "expected"), [
    ("v + w", (4.0, 2.0)), ("v - w", (2.0, 6.0)), ("-v", (-3.0, -4.0)), ("2 * v", (6.0, 8.0)),
    ("v * 2", (6.0, 8.0)), ("v / 2", (1.5, 2.0)), ("vec(x, y)", (2.0, 0.5)), ("x / 1 m * w", (2.0, -4.0)),
    ("(v + w) / 2 - w", (1.0, 3.0)), ("v / 0", (math.inf, math.inf)), ("-v / 0", (-math.inf, -math.inf)),
])
def test_vectors(expr: str, expected: tuple[float, float]) -> None:
    assert vec_value(expr) == expected


@pytest.mark.parametrize(("pred", "expected"), [
    ("x < y", False), ("y < x", True), ("x <= x", True), ("x > y", True), ("x >= 2 m", True),
    ("x == 200 cm", True), ("x != y", True), ("x == y", False),
    ("z / z < 1", False), ("z / z >= 1", False), ("z / z == z / z", False), ("z / z != z / z", True),
    ("b", True), ("c", False), ("!b", False), ("!c", True), ("b && c", False), ("b || c", True),
    ("b && !c", True), ("c || c", False), ("b == c", False), ("b != c", True), ("c == c", True),
    ("true", True), ("false", False), ("!(b && c) && (b || c)", True), ("c && b || b", True),
    ("c && (b || b)", False), ("x / z > 1e308", True), ("-x / z < -1e308", True),
])
def test_predicates(pred: str, expected: bool) -> None:
    assert holds(pred) is expected


def test_params_default_and_override() -> None:
    policy = _policy("from A { to B when x < p * 5; }\n")
    assert step(policy, "A", STATE) == "B"                     # 2 m < 50 cm * 5
    assert step(policy, "A", STATE, {"p": 0.3}) == "A"         # 2 m < 1.5 m fails: stay
    assert policy.default_params() == {"p": 0.5}


def test_first_match_wins() -> None:
    policy = _policy("from A {\n to B when b;\n to C when b;\n to D when true;\n}\n")
    assert step(policy, "A", STATE) == "B"
    assert step(policy, "A", {**STATE, "b": False}) == "D"
    rule = explain(policy, "A", STATE)
    assert rule is not None and (rule.target, rule.line) == ("B", rule.span.line)


def test_stays_when_nothing_holds() -> None:
    policy = _policy("from A {\n to B when c;\n to C when x < y;\n}\n")
    assert step(policy, "A", STATE) == "A"
    assert explain(policy, "A", STATE) is None
    assert step(policy, "B", STATE) == "B"  # an action with no block always stays


def test_blocks_for_several_sources() -> None:
    policy = _policy("from A, B {\n to C when b;\n}\nfrom C {\n to A when c;\n}\n")
    assert step(policy, "A", STATE) == "C"
    assert step(policy, "B", STATE) == "C"
    assert step(policy, "C", STATE) == "C"
    assert step(policy, "D", STATE) == "D"


def test_several_blocks_for_one_source_in_file_order() -> None:
    policy = _policy("from A {\n to B when c;\n}\nfrom B {\n to A when b;\n}\nfrom A, C {\n"
                     " to D when b;\n}\nfrom A {\n to C when true;\n}\n")
    assert [r.target for r in policy.rules_from("A")] == ["B", "D", "C"]
    assert step(policy, "A", STATE) == "D"
    assert step(policy, "A", {**STATE, "b": False}) == "C"


def test_pinning_stay() -> None:
    """`to A when …` inside `from A` stays ahead of later lines."""
    policy = _policy("from A {\n to A when b;\n to B when true;\n}\n")
    assert step(policy, "A", STATE) == "A"
    assert step(policy, "A", {**STATE, "b": False}) == "B"


def test_fn_helpers_are_inlined() -> None:
    extra = "fn near(q: num[m], limit: num[m]) -> bool = q < limit;\nfn twice(q: num['D]) -> num['D] = q + q;\n"
    policy = _policy("from A { to B when near(twice(y), x) && twice(1 s) > 1.5 s; }\n", extra)
    assert step(policy, "A", STATE) == "B"
    assert step(policy, "A", {**STATE, "y": 1.5}) == "A"
    assert not any(isinstance(r.pred, ir.Prim) and r.pred.name == "near" for r in policy.rules)


def test_socnav_door_example() -> None:
    comp = compile_file("examples/door.asp")
    assert comp.policy is not None
    far = {"goal": (8.0, 0.0), "target": (1.0, 0.0), "robot_vel": (1.0, 0.0),
           "human_pos": [(100.0, 0.0)] * 3, "human_vel": [(0.0, 0.0)] * 3, "human_present": [False] * 3,
           "door_open": True, "door_pos": (10.0, 0.0)}
    assert step(comp.policy, "GoAlone", far) == "GoAlone"
    assert step(comp.policy, "GoAlone", {**far, "door_open": False, "door_pos": (1.0, 0.0)}) == "Halt"
    close = {**far, "human_pos": [(1.5, 0.0), (4.0, 0.0), (100.0, 0.0)], "human_present": [True, True, False]}
    assert step(comp.policy, "GoAlone", close) == "Pass"       # gap 2.5 m > 1 m, closing 1 m/s > 0
    crowded = {**close, "human_pos": [(1.5, 0.0), (2.0, 0.0), (100.0, 0.0)]}
    assert step(comp.policy, "GoAlone", crowded) == "Follow"   # gap 0.5 m: follow
    assert step(comp.policy, "Follow", far) == "GoAlone"
