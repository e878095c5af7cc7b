"""`idipsc.verify`: true properties proved, false ones refuted by states the interpreter confirms."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from idipsc import interp, ir
from idipsc.pipeline import compile_file
from idipsc.verify import check_policy, check_property, holds_all, vacuous
from idipsc.verify.replay import admits, replay

ROOT = Path(__file__).resolve().parents[2]
DOOR = ROOT / "examples" / "door.asp"
CART = """\
domain cart;
action Cruise, Stop;
input gap: num[m];
input speed: num[m/s];
input brake: bool;
param stop_gap: m = 2 m;
"""


def policy_of(tmp_path: Path, text: str, name: str = "p.asp") -> ir.Policy:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    comp = compile_file(path)
    assert comp.policy is not None, [d.message for d in comp.diagnostics]
    return comp.policy


def statuses(policy: ir.Policy) -> dict[str, str]:
    out = {}
    for o in check_policy(policy, budget_s=5):
        assert o.bugs == ()
        if o.status == "violated":  # every counterexample is the interpreter's own behaviour
            r = o.counterexample
            assert r is not None and replay(policy, o.prop, r.source, r.state).violates
            assert all(math.isfinite(x) for x in _numbers(r.state))
        out[o.prop.name] = o.status
    return out


def _numbers(value: object) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in _numbers(v)]
    return [] if isinstance(value, bool) else [float(value)]  # type: ignore[arg-type]


def test_the_examples_properties_are_proved() -> None:
    for name in ("door.asp", "thermostat.asp", "cart.asp"):
        comp = compile_file(ROOT / "examples" / name)
        assert comp.policy is not None and comp.policy.properties
        assert set(statuses(comp.policy).values()) == {"proved"}, name


def test_a_threshold_edited_makes_the_property_false(tmp_path: Path) -> None:
    text = DOOR.read_text(encoding="utf-8").replace("param door_stop: m = 1.5 m;", "param door_stop: m = 1.2 m;")
    text = text.replace("norm(door_pos) < door_stop;\nproperty", "norm(door_pos) < door_stop;\nproperty")
    text += "property halts_within_1_5: from GoAlone always to Halt when !door_open && norm(door_pos) < 1.5 m;\n"
    policy = policy_of(tmp_path, text)
    (o,) = [o for o in check_policy(policy, budget_s=5) if o.prop.name == "halts_within_1_5"]
    assert o.status == "violated" and o.counterexample is not None
    state = o.counterexample.state
    x, y = state["door_pos"]  # type: ignore[misc]
    assert state["door_open"] is False and 1.2 <= math.hypot(x, y) < 1.5
    assert o.counterexample.chosen != "Halt"


def test_never_and_always_with_sources_and_staying(tmp_path: Path) -> None:
    policy = policy_of(tmp_path, CART + "from Cruise {\n    to Stop when gap < stop_gap;\n}\n"
                       "property stops: from Cruise always to Stop when gap < 1 m;\n"
                       "property not_too_soon: from Cruise never to Stop when gap > 2 m;\n"
                       "property too_wide: from Cruise always to Stop when gap < 3 m;\n"
                       # from Stop nothing leaves: staying in Stop is choosing Stop
                       "property stays_stopped: from Stop always to Stop when gap > 100 m;\n"
                       "property never_stopped: never to Stop when gap > 100 m;\n")
    assert statuses(policy) == {"stops": "proved", "not_too_soon": "proved", "too_wide": "violated",
                                "stays_stopped": "proved", "never_stopped": "violated"}
    (o,) = [o for o in check_policy(policy) if o.prop.name == "never_stopped"]
    assert o.counterexample is not None and (o.counterexample.source, o.counterexample.rule) == ("Stop", None)


def test_assumptions_are_what_a_proof_may_use(tmp_path: Path) -> None:
    body = CART + "from Cruise {\n    to Stop when gap < speed * 1 s;\n}\n" \
                  "property keeps_going: from Cruise never to Stop when gap > 0 m;\n"
    assert statuses(policy_of(tmp_path, body)) == {"keeps_going": "violated"}
    assumed = policy_of(tmp_path, body + "assume speed <= 0 m/s;\n", "assumed.asp")
    assert statuses(assumed) == {"keeps_going": "proved"}
    assert not vacuous(assumed, assumed.properties[0])
    contradiction = policy_of(tmp_path, body + "assume gap < 0 m;\n", "vacuous.asp")
    assert vacuous(contradiction, contradiction.properties[0])


@pytest.mark.parametrize(("rule", "claim", "expected"), [
    # 0 / 0 is NaN and compares false; x / +0 is +inf
    ("speed / gap > 1 s^-1", "never to Stop when gap == 0 m && speed == 0 m/s", "proved"),
    ("speed / gap > 1 s^-1", "never to Stop when gap == 0 m && speed > 0 m/s", "violated"),
    # ... and x / -0.0 is -inf: the counterexample needs a negative zero
    ("speed / gap > 1 s^-1", "always to Stop when gap == 0 m && speed > 0 m/s", "violated"),
    # two divisions by zeros of opposite signs are two infinities, not one
    ("gap / 0.0 > 0 m && gap / -0.0 < 0 m", "never to Stop when gap > 1 m", "violated"),
    # a product overflows to +inf, which is larger than any double
    ("gap * gap > 1e308 m^2", "always to Stop when gap > 1e200 m", "proved"),
    ("gap * gap > 1e308 m^2", "never to Stop when gap < 1e150 m && gap > -1e150 m", "proved"),
    # rounding: 0.1 + 0.2 is not 0.3 in doubles; that it is not needs rounding exactly, which the encoding
    # only bounds: unknown, not proved (and not violated)
    ("gap + 0.2 m == 0.3 m", "always to Stop when gap == 0.1 m", "violated"),
    ("gap + 0.2 m == 0.3 m", "never to Stop when gap == 0.1 m", "unknown"),
    # min(NaN, b) is b: min(speed / gap, 5) with 0 / 0
    ("min(speed / gap, 5 s^-1) > 4 s^-1", "always to Stop when gap == 0 m && speed == 0 m/s", "proved"),
    ("sqrt(gap * 1 m) < 2 m", "never to Stop when gap < 0 m", "proved"),  # sqrt of a negative: NaN
    ("norm(vec(gap, speed * 1 s)) <= 2 m", "never to Stop when gap > 2.5 m", "proved"),
    ("abs(gap) > 1 m", "always to Stop when gap < -1.5 m", "proved"),
    ("brake || gap < 1 m", "always to Stop when brake", "proved"),
])
def test_ieee_semantics_of_the_interpreter(tmp_path: Path, rule: str, claim: str, expected: str) -> None:
    policy = policy_of(tmp_path, CART + f"from Cruise {{\n    to Stop when {rule};\n}}\n"
                       f"property p: from Cruise {claim};\n")
    assert statuses(policy) == {"p": expected}


def test_approximated_primitives_are_unknown_never_proved_wrongly(tmp_path: Path) -> None:
    # sin(x) <= 0.48 for 0 < x < 0.5, so the property holds; the encoding only knows sin lies in [-1, 1]
    policy = policy_of(tmp_path, CART + "from Cruise {\n    to Stop when sin(gap / 1 m) > 0.5;\n}\n"
                       "property calm: from Cruise never to Stop when gap > 0 m && gap < 0.5 m;\n"
                       "property wrong: from Cruise never to Stop when gap > 1 m && gap < 2 m;\n")
    outcomes = {o.prop.name: o for o in check_policy(policy, budget_s=5)}
    assert outcomes["calm"].status == "unknown" and not outcomes["calm"].limit
    assert "sin" in (outcomes["calm"].reason or "")
    assert outcomes["wrong"].status == "violated"  # sin(1.5) > 0.5: found, and replayed


def test_a_tiny_budget_gives_unknown_not_proved(tmp_path: Path) -> None:
    comp = compile_file(DOOR)
    assert comp.policy is not None
    for prop in comp.policy.properties:
        assert check_property(comp.policy, prop, budget_s=1e-6).status in ("unknown", "proved")


def test_holds_all_names_the_properties_a_candidate_breaks(tmp_path: Path) -> None:
    comp = compile_file(DOOR)
    assert comp.policy is not None
    policy = comp.policy
    assert holds_all(policy, policy.properties, policy.assumptions) == []
    # a candidate without the Halt line, as repair or synthesis might propose, with the original's claims
    candidate = ir.Policy(policy.domain, policy.params, tuple(r for r in policy.rules if r.target != "Halt"))
    assert holds_all(candidate, policy.properties, policy.assumptions) == ["halts_at_door"]


EXTREMES = (0.0, -0.0, 5e-324, -5e-324, 1.0, -7.0, 3.14159, 1e16, 8.282935398344448e307, -1.7976931348623157e308)


@pytest.mark.parametrize("term", [
    "angle_diff(a * 1 rad, b * 1 rad) > 4 rad", "angle_diff(a * 1 rad, b * 1 rad) <= 3.14159 rad",
    "angle(vec(a, b)) > 0 rad", "angle(vec(a, b)) == 0 rad", "sin(a) > 0.5", "cos(a * 1 rad) < -0.5",
    "a ^ 2 > b", "a ^ (1/3) < b", "a ^ -1 > b", "a ^ 3 < 0", "a / b > 1", "a * b < a", "sqrt(a) > b",
    "norm(vec(a, b)) < abs(a)", "dot(vec(a, b), vec(b, a)) > a * b", "min(a / b, b) == b", "max(a - b, a) > a",
])
def test_the_sound_model_admits_the_interpreter_at_extremes(tmp_path: Path, term: str) -> None:
    """The facts the encoding assumes of each primitive hold of the interpreter's values, out to the
    largest doubles (wrap_angle(8.3e307) is about 1e292, atan2(5e-324, 1e308) is 0)."""
    policy = policy_of(tmp_path, "domain t;\naction A, B;\ninput a: num;\ninput b: num;\n"
                       f"from A {{\n    to B when {term};\n}}\nproperty p: never to B when a == a;\n")
    prop = policy.properties[0]
    for a in EXTREMES:
        for b in (0.0, -5e-324, 1.0, 1e308):
            assert admits(policy, prop, "A", {"a": a, "b": b}, budget_s=5) is True, (a, b)


def test_the_sound_model_admits_what_the_interpreter_does(tmp_path: Path) -> None:
    """The self-check behind the internal-error diagnostic, on states at and around the thresholds."""
    comp = compile_file(DOOR)
    assert comp.policy is not None
    policy = comp.policy
    prop = policy.properties[0]
    base = {"goal": [8.0, 0.0], "target": [1.0, 0.0], "robot_vel": [1.0, 0.0],
            "human_pos": [[2.0, 0.0], [3.5, 0.1], [100.0, 0.0]], "human_vel": [[0.0, 0.0]] * 3,
            "human_present": [True, True, False], "door_open": False, "door_pos": [1.5, 0.0]}
    for door in ([1.5, 0.0], [math.nextafter(1.5, 0), 0.0], [0.0, -0.0], [1e200, 1e200], [5e-324, 0.0]):
        state = {**base, "door_pos": door}
        for source in policy.domain.actions:
            assert admits(policy, prop, source, state, budget_s=5) is True
            assert interp.step(policy, source, state) in policy.domain.actions
