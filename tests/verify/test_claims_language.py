"""`assume` and `property` in the language: parsing, checking, formatting, and code that ignores them."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from idipsc import ir
from idipsc.backend.c import emit_c
from idipsc.backend.python import emit_python, load_module
from idipsc.cli import main
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import format_text

ROOT = Path(__file__).resolve().parents[2]
CART = """\
domain cart;
action Cruise, Stop;
input gap: num[m];
input speed: num[m/s];
param stop_gap: m = 2 m;
from Cruise {
    to Stop when gap < stop_gap;
}
"""


def _compile(tmp_path: Path, text: str, name: str = "cart.asp") -> object:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return compile_file(path)


def _codes(comp: object) -> list[str]:
    return [d.code for d in comp.diagnostics]  # type: ignore[attr-defined]


def test_properties_and_assumptions_lower_to_the_ir(tmp_path: Path) -> None:
    comp = _compile(tmp_path, CART + "assume speed >= 0 m/s;\n"
                    "property stops: from Cruise always to Stop when gap < 1 m;\n"
                    "property cruises: never to Stop when gap > 3 m && speed > 1 m/s;\n")
    policy = comp.policy  # type: ignore[attr-defined]
    assert policy is not None and _codes(comp) == []
    stops, cruises = policy.properties
    assert (stops.name, stops.mode, stops.sources, stops.target, stops.line) == ("stops", "always", ("Cruise",),
                                                                                "Stop", 10)
    assert cruises.mode == "never" and cruises.sources == ("Cruise", "Stop")  # no `from`: every action
    assert isinstance(cruises.pred, ir.Logic) and len(policy.assumptions) == 1
    # they take no part in what the policy is: a policy without them is equal to it
    assert policy == ir.Policy(policy.domain, policy.params, policy.rules, policy.path)


@pytest.mark.parametrize(("claim", "code"), [
    ("property p: never to Stop when gap < 1 s;", "dim-mismatch"),
    ("property p: never to Stop when gap;", "type-mismatch"),
    ("property p: from Fly never to Stop when gap < 1 m;", "unknown-action"),
    ("property p: never to gap when gap < 1 m;", "unknown-action"),
    ("property p: never to Stop when gap < ??;", "has-holes"),
    ("assume ??;", "has-holes"),
    ("assume gap + 1 m;", "type-mismatch"),
    ("property p: never to Stop when nope;", "unknown-name"),
])
def test_claims_are_checked_like_predicates(tmp_path: Path, claim: str, code: str) -> None:
    comp = _compile(tmp_path, CART + claim + "\n")
    assert code in _codes(comp) and comp.policy is None  # type: ignore[attr-defined]


def test_two_properties_with_one_name_are_a_duplicate(tmp_path: Path) -> None:
    comp = _compile(tmp_path, CART + "property p: never to Stop when gap > 3 m;\n"
                    "property p: always to Stop when gap < 1 m;\n"
                    "property stop_gap: always to Stop when gap < 1 m;\n")  # a param's name is fine
    assert _codes(comp) == ["duplicate"]


def test_the_new_keywords_are_still_names(tmp_path: Path) -> None:
    text = ("domain d;\naction A, B;\ninput never: bool;\ninput always: bool;\ninput property: bool;\n"
            "input assume: bool;\nfrom A {\n    to B when never && always && property && assume;\n}\n"
            "property never: never to B when !never;\nassume always || !always;\n")
    comp = _compile(tmp_path, text, "d.asp")
    assert comp.policy is not None and _codes(comp) == []  # type: ignore[attr-defined]


def test_fmt_lays_out_claims_and_keeps_them(tmp_path: Path) -> None:
    text = ("domain d;\naction A, B;\ninput x: num[m];\n// facts\nassume   x >= 0 m ;  // trailing\n"
            "property   p :from A,B  never to B when x>1 m;\n"
            "property long_one: always to A when x < 0.5 m || x > 100000000000 m && x > 200000000000 m && "
            "x > 300000000000 m && x > 400000000000 m;\n")
    out = format_text(text)
    assert out == ("domain d;\naction A, B;\ninput x: num[m];\n// facts\nassume x >= 0 m;     // trailing\n"
                   "property p: from A, B never to B when x > 1 m;\n"
                   "property long_one: always to A when x < 0.5 m\n"
                   "                                 || x > 100000000000 m\n"
                   "                                 && x > 200000000000 m\n"
                   "                                 && x > 300000000000 m\n"
                   "                                 && x > 400000000000 m;\n")
    assert format_text(out) == out and parse_module(out) == parse_module(text)


def test_fmt_leaves_the_examples_as_they_are() -> None:
    for path in sorted((ROOT / "examples").glob("*.asp")):
        text = path.read_text(encoding="utf-8")
        assert format_text(text, str(path)) == text, path


def test_check_warns_about_vacuous_properties(tmp_path: Path) -> None:
    path = tmp_path / "cart.asp"
    path.write_text(CART + "assume gap >= 0 m;\nproperty never_close: never to Stop when gap < -1 m;\n"
                    "property fine: from Cruise always to Stop when gap < 1 m;\n", encoding="utf-8")
    result = CliRunner().invoke(main, ["check", str(path)])
    assert result.exit_code == 0, result.output
    assert "warning[vacuous]: property 'never_close' is vacuous" in result.stderr
    assert "'fine'" not in result.stderr and "1 warning" in result.stdout


def test_emitted_code_names_the_properties_and_ignores_them(tmp_path: Path) -> None:
    comp = _compile(tmp_path, CART + "property stops: from Cruise always to Stop when gap < 1 m;\n")
    policy = comp.policy  # type: ignore[attr-defined]
    source = emit_python(policy, name="cart")
    assert "Properties stated in the source: stops; 0 assumptions." in source
    header, _ = emit_c(policy, name="cart")
    assert " * Properties stated in the source: stops; 0 assumptions." in header
    step = load_module(source, "cart").step
    assert step("Cruise", {"gap": 1.5, "speed": 0.0}) == "Stop"
    bare = _compile(tmp_path, CART, "bare.asp").policy  # type: ignore[attr-defined]
    assert "Properties" not in emit_python(bare, name="bare") and "Properties" not in emit_c(bare, name="bare")[0]
