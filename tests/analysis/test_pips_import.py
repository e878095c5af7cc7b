"""import-pips: each shipped pips policy folder becomes an `.asp` file that checks and means what pips ran."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from analysis_support import build_examples, pips_examples, policy_from_text
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from pips_reference import decisions

from idipsc import ir
from idipsc.analysis.localize import localize
from idipsc.analysis.vector import decide, rule_values
from idipsc.cli import main
from idipsc.demos.validate import conform
from idipsc.diagnostics import InputFileError
from idipsc.pipeline import compile_file
from idipsc.pips_import import PipsPolicy, PipsRule, import_pips, read_pips_policy, split_names, to_asp
from idipsc.pips_translate import ObstacleInput

PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"  # bundled, see its README
FOLDERS = sorted(p.parent for p in PIPS.glob("*/*/*_*.json") if p.parent.name not in ("evals", "examples")
                 and p.name != "merged.json")
FOLDERS = sorted(set(FOLDERS) | {p for p in (PIPS / "policies").iterdir() if p.is_dir()})
OBST = ObstacleInput("human_states", 10)
needs_data = pytest.mark.skipif(not PIPS.is_dir(), reason="the pips data is not shipped here")


# ---------------------------------------------------------------------------------- every shipped folder
@needs_data
@pytest.mark.parametrize("semantics", ["pips", "fixed"])
@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_pips_folder_imports_and_checks(folder: Path, semantics: str, tmp_path: Path) -> None:
    text = import_pips(folder, semantics, obstacles=OBST)  # type: ignore[arg-type]
    comp = compile_file(tmp_path / "imported.asp", text)
    assert comp.ok and not comp.diagnostics, [d.message for d in comp.diagnostics]
    assert comp.policy is not None
    pol = read_pips_policy(folder)
    for a in pol.actions:  # the lines out of each action in the order pips tries them
        assert [r.target for r in comp.policy.rules_from(a)] == [r.target for r in pol.rules if r.source == a]
    assert f"Operator semantics: {semantics}" in text


@needs_data
def test_transitions_txt_gives_the_order_and_the_files_consulted() -> None:
    pol = read_pips_policy(PIPS / "policies" / "cobot")
    text = (PIPS / "policies/cobot/transitions.txt").read_text()
    listed = [tuple(line.split()) for line in text.splitlines()]
    assert [(r.source, r.target) for r in pol.rules] == listed
    assert sorted(r.file for r, _ in pol.unused) == ["Follow_Follow.json", "GoAlone_GoAlone.json",
                                                    "Halt_Halt.json"]
    assert pol.actions == ("GoAlone", "Halt", "Follow")  # socnav's order: GoAlone, the initial action, first


@needs_data
def test_without_transitions_txt_self_transitions_are_comments() -> None:
    text = import_pips(PIPS / "experiments/nice/dipsl3", obstacles=OBST)
    assert "// Halt_Halt.json (a self-transition" in text
    policy = policy_from_text(text)
    assert all(r.source != r.target for r in policy.rules)


# ---------------------------------------------------------------------------------------- action names
def test_split_names_with_underscores() -> None:
    got = split_names(["GO_ALONE_STOP", "STOP_FOLLOW", "FOLLOW_GO_ALONE", "GO_ALONE_GO_ALONE"])
    assert got == {"GO_ALONE_STOP": ("GO_ALONE", "STOP"), "STOP_FOLLOW": ("STOP", "FOLLOW"),
                   "FOLLOW_GO_ALONE": ("FOLLOW", "GO_ALONE"), "GO_ALONE_GO_ALONE": ("GO_ALONE", "GO_ALONE")}


def test_ambiguous_names_need_actions() -> None:
    with pytest.raises(InputFileError, match="more than one way"):
        split_names(["A_B_C"])
    assert split_names(["A_B_C"], ["A_B", "C"]) == {"A_B_C": ("A_B", "C")}
    with pytest.raises(InputFileError, match="cannot split"):
        split_names(["A_B_C"], ["X", "Y"])


# ------------------------------------------------------------------------------ operator semantics
def var(name: str, type_: int = 3, dim: tuple[int, int, int] = (1, 0, 0)) -> dict[str, Any]:
    return {"node": "Var", "name": name, "type": type_, "dim": list(dim)}


def op(kind: str, name: str, *args: dict[str, Any]) -> dict[str, Any]:
    if kind == "UnOp":
        return {"node": "UnOp", "op": name, "input": args[0]}
    return {"node": "BinOp", "op": name, "left": args[0], "right": args[1]}


def param(value: float, name: str = "pX1") -> dict[str, Any]:
    return {"node": "Param", "name": name, "value": {"node": "Num", "value": value, "dim": [0, 0, 0]}}


def one_rule(tree: dict[str, Any], semantics: str) -> ir.Policy:
    pol = PipsPolicy("mem", ("A", "B"), (PipsRule("A", "B", "A_B.json", tree),), (), "file names")
    return policy_from_text(to_asp(pol, semantics, obstacles=ObstacleInput("obst", 3)))  # type: ignore[arg-type]


def fires(policy: ir.Policy, state: dict[str, object], params: dict[str, float] | None = None) -> bool:
    domain = policy.domain
    full = {s.name: state.get(s.name, [[0.0, 0.0]] * (s.size or 0) if s.size else [0.0, 0.0]) for s in
            domain.inputs}
    ex = build_examples(domain, [full], ["A"], ["A"])
    return bool(rule_values(policy, ex, params)[0][0])


@pytest.mark.parametrize(("tree", "state", "pips", "fixed"), [
    # Norm: squared in pips; |(3, 0)| = 3, squared 9
    (op("BinOp", "Gt", op("UnOp", "Norm", var("u")), param(4.0)), {"u": [3.0, 0.0]}, True, False),
    # SqDist: the plain distance in pips: |(3, 0) - (0, 4)| = 5, squared 25
    (op("BinOp", "Gt", op("BinOp", "SqDist", var("u"), var("v")), param(10.0)),
     {"u": [3.0, 0.0], "v": [0.0, 4.0]}, False, True),
    # Cross: pips adds: (1, 2) x (3, 4) is 1*4 + 2*3 = 10 in pips, 1*4 - 2*3 = -2 as a cross product
    (op("BinOp", "Gt", op("BinOp", "Cross", var("u"), var("v")), param(0.0)),
     {"u": [1.0, 2.0], "v": [3.0, 4.0]}, True, False),
    # Gt needs a 1e-6 margin in pips
    (op("BinOp", "Gt", op("UnOp", "VecX", var("u")), param(1.0)), {"u": [1.0000005, 0.0]}, False, True),
    (op("BinOp", "Lt", op("UnOp", "VecX", var("u")), param(1.0)), {"u": [0.9999995, 0.0]}, False, True),
    # AngleDist: the unsigned wrapped difference, the same in both
    (op("BinOp", "Lt", op("BinOp", "AngleDist", op("UnOp", "Angle", var("u")), op("UnOp", "Angle", var("v"))),
        param(0.2)), {"u": [-1.0, 0.1], "v": [-1.0, -0.1]}, True, True),
])
def test_operator_semantics(tree: dict[str, Any], state: dict[str, object], pips: bool, fixed: bool) -> None:
    assert fires(one_rule(tree, "pips"), state) is pips
    assert fires(one_rule(tree, "fixed"), state) is fixed


def test_repaired_thresholds_are_summed_in_float32() -> None:
    summed = {"node": "BinOp", "op": "Plus", "left": param(0.1), "right": param(0.2, "pX2")}
    text = to_asp(PipsPolicy("mem", ("A", "B"), (PipsRule("A", "B", "A_B.json", op(
        "BinOp", "Gt", op("UnOp", "VecX", var("u")), summed)),), (), "file names"), "pips")
    expected = float(np.float32(np.float32(0.1) + np.float32(0.2)))
    assert f"= {expected!r} m;" in text and "summed in float32" in text


def test_unsupported_operator_is_an_input_error() -> None:
    tree = op("BinOp", "Gt", op("BinOp", "TimeToStop", var("u"), var("v")), param(1.0))
    pol = PipsPolicy("mem", ("A", "B"), (PipsRule("A", "B", "A_B.json", tree),), (), "file names")
    with pytest.raises(InputFileError, match="TimeToStop"):
        to_asp(pol, "pips")


# ---------------------------------------------------------------------- StraightFreePathLength, unrolled
def free_path(v: list[float], obstacles: list[list[float]]) -> float:
    """pips' StraightFreePathLength in float64, with the operations the translation uses."""
    length = (v[0] * v[0] + v[1] * v[1]) ** 0.5
    fpl = length
    for x, y in obstacles:
        if abs(y) > 0.62 or x <= 0:
            continue
        fpl = min(fpl, x - 0.9)
    if fpl == length:
        return 9999.0
    return max(fpl, 0.0)


SFPL_OPS = {"Gt": lambda a, b: a > b, "Lt": lambda a, b: a < b, "Gte": lambda a, b: a >= b,
            "Lte": lambda a, b: a <= b}
SFPL_POLICIES = {name: one_rule(op("BinOp", name, op("UnOp", "StraightFreePathLength", var("target")),
                                   param(1.0)), "fixed") for name in SFPL_OPS}
coord = st.one_of(st.sampled_from([-1.0, 0.0, 0.5, 0.62, -0.62, 0.63, 0.9, 1.0, 2.0, 3.0]),
                  st.floats(-5, 5, allow_nan=False))


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(sorted(SFPL_OPS)), v=st.tuples(coord, coord).map(list),
       obstacles=st.lists(st.tuples(coord, coord).map(list), min_size=3, max_size=3),
       th=st.one_of(st.sampled_from([0.0, -0.5, 0.1, 1.1, 9999.0, 10000.0]), st.floats(-3, 6)),
       tie=st.booleans())
def test_free_path_unrolled_equals_the_loop(name: str, v: list[float], obstacles: list[list[float]],
                                            th: float, tie: bool) -> None:
    if tie:  # a threshold exactly at an obstacle's free length
        th = obstacles[0][0] - 0.9
    policy = SFPL_POLICIES[name]
    got = fires(policy, {"target": v, "obst": obstacles}, {"A_B_pX1": th})
    assert got == SFPL_OPS[name](free_path(v, obstacles), th)


# ------------------------------------------------------- satisfaction on the demonstrations they came from
def imported(folder: Path, semantics: str = "pips") -> ir.Policy:
    return policy_from_text(import_pips(folder, semantics, obstacles=OBST))  # type: ignore[arg-type]


@needs_data
def test_nice_dipsl3_on_nice_dipr_matches_baseline() -> None:
    """BASELINE.md: the shipped nice/dipsl3 scores 0.730 on all timesteps of nice_dipr (pips semantics),
    "always stay" 0.992, and catches 1 of the 8 transitions at their own timestep."""
    policy = imported(PIPS / "experiments/nice/dipsl3")
    data = PIPS / "experiments/nice_dipr/merged.json"
    ex = conform(pips_examples(data), policy.domain, str(data))
    loc = localize(policy, ex, tolerance=0)
    assert loc.examples == 1054
    assert loc.satisfaction == pytest.approx(0.730, abs=0.002)  # float64 here, float32 in pips: 1 step
    assert round(loc.baseline_stay, 3) == 0.992
    assert (loc.caught_switches, loc.demonstrated_switches) == (1, 8)


@needs_data
@pytest.mark.parametrize(("folder", "data"), [
    ("experiments/nice/dipsl3", "experiments/nice_dipr/merged.json"),
    ("experiments/nice_srtr/srtr", "experiments/nice_srtr/merged.json"),
])
@pytest.mark.parametrize("semantics", ["pips", "fixed"])
def test_imported_policy_decides_as_pips(folder: str, data: str, semantics: str) -> None:
    """Example by example against a float32 re-implementation of pips' interpreter: all equal but for
    values within float32 rounding of a threshold (at most 2 per thousand)."""
    policy = imported(PIPS / folder, semantics)
    ex = conform(pips_examples(PIPS / data), policy.domain, data)
    got = [policy.domain.actions[i] for i in decide(policy, ex)]
    steps = json.loads((PIPS / data).read_text())
    order = [(r.source, r.target) for r in read_pips_policy(PIPS / folder).rules]
    want = decisions(PIPS / folder, steps, order, fixed=semantics == "fixed")
    differ = sum(a != b for a, b in zip(got, want, strict=True))
    assert differ <= 2 * len(steps) // 1000 + 1


# ---------------------------------------------------------------------------------------------- the CLI
@needs_data
def test_cli_writes_a_file_that_checks(tmp_path: Path) -> None:
    out = tmp_path / "nice.asp"
    result = CliRunner().invoke(main, ["import-pips", str(PIPS / "experiments/nice/dipsl3"), "-o", str(out),
                                       "--semantics", "fixed"])
    assert result.exit_code == 0, result.output
    assert compile_file(out).ok
    checked = CliRunner().invoke(main, ["check", str(out)])
    assert checked.exit_code == 0, checked.output


def test_cli_bad_folder_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "A_B.json").write_text("{ not json")
    out = tmp_path / "out.asp"
    result = CliRunner().invoke(main, ["import-pips", str(tmp_path), "-o", str(out)])
    assert result.exit_code == 3
    assert "not JSON" in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_cli_rejects_a_bad_obstacles_option(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["import-pips", str(tmp_path), "--obstacles", "humans"])
    assert result.exit_code == 2
