"""The hand-written SOCNAV domain (for code that must not parse) is exactly what stdlib/socnav.asp declares."""

from __future__ import annotations

from idipsc.domain import SOCNAV
from idipsc.pipeline import compile_file


def test_socnav_matches_the_stdlib_file() -> None:
    comp = compile_file("uses_socnav.asp", "use socnav;\n")
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    assert comp.policy.domain == SOCNAV
    assert comp.policy.domain.actions[0] == "GoAlone"  # the first declared action is the initial one


def test_inline_domain_is_named_by_its_declaration() -> None:
    comp = compile_file("thermo.asp", "domain thermo;\naction Idle, Heat;\ninput t: num;\n")
    assert comp.policy is not None
    assert (comp.policy.domain.name, comp.policy.domain.actions) == ("thermo", ("Idle", "Heat"))
    unnamed = compile_file("plain.asp", "action Idle, Heat;\n")
    assert unnamed.policy is not None and unnamed.policy.domain.name == "plain"  # the file's stem
