"""Every examples/*.asp emits, compiles with the strict flags, and chooses as the interpreter does."""

from __future__ import annotations

import random
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from idipsc import interp, ir
from idipsc.backend.c import emit_c
from idipsc.backend.python import emit_python, load_module, step_function_from_file
from idipsc.diagnostics import ProgramError
from idipsc.domain import Domain
from idipsc.pipeline import compile_file, load_policy

from .c_harness import GCC, CPolicy, check_compiles
from .program_strategies import constants

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PROGRAMS = sorted(EXAMPLES.glob("*.asp"))
DEMO_SUFFIXES = (".mcap", ".jsonl")


def _has_holes(path: Path) -> bool:
    comp = compile_file(path)
    return comp.lowered is not None and bool(comp.lowered.pred_holes or comp.lowered.param_holes)


def hallway_states(domain: Domain, consts: list[float], n: int, seed: int) -> Iterator[dict[str, object]]:
    """States as the hallway produces them (absent humans 100 m ahead, at rest), with thresholds hit exactly
    now and then: a human or the door at a distance that equals one of the program's constants."""
    rng = random.Random(seed)
    for _ in range(n):
        state: dict[str, object] = {}
        for spec in domain.inputs:
            def one(kind: str) -> object:
                if kind == "bool":
                    return rng.random() < 0.5
                if kind == "num":
                    return rng.choice([rng.uniform(-5, 5), *consts[:4], 0.0])
                if consts and rng.random() < 0.2:
                    return [rng.choice(consts), 0.0]  # norm() of this is the constant, exactly
                return rng.choice([[rng.uniform(-2, 8), rng.uniform(-2, 2)], [100.0, 0.0], [0.0, 0.0]])

            state[spec.name] = one(spec.kind) if spec.size is None else [one(spec.kind) for _ in range(spec.size)]
        present = state.get("human_present")
        if isinstance(present, list):
            for i, here in enumerate(present):
                if not here:  # an empty slot, as the simulator fills it
                    state["human_pos"][i] = [100.0, 0.0]  # type: ignore[index]
                    state["human_vel"][i] = [0.0, 0.0]  # type: ignore[index]
        yield state


def _demo_states(policy: ir.Policy) -> Iterator[tuple[str, dict[str, object]]]:
    """(previous action, state) of every demonstration shipped in examples/, once the readers exist."""
    try:
        from idipsc.demos.load import load_demos
    except ImportError:
        return
    from idipsc.diagnostics import InputFileError

    for path in sorted(p for p in EXAMPLES.iterdir() if p.suffix in DEMO_SUFFIXES):
        try:
            examples = load_demos(path, policy.domain)
        except InputFileError:
            continue  # demonstrations of another domain
        for i in range(len(examples)):
            yield policy.domain.actions[int(examples.prev[i])], examples.state(i)


@pytest.mark.parametrize("asp", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_example_emits_or_is_refused(asp: Path) -> None:
    if _has_holes(asp):
        with pytest.raises(ProgramError) as info:
            load_policy(asp)
        assert info.value.diagnostics[0].code == "has-holes"
        return
    policy, _ = load_policy(asp)
    assert emit_python(policy, name=asp.stem)
    assert all(emit_c(policy, name=asp.stem))


@pytest.mark.skipif(GCC is None, reason="needs gcc")
@pytest.mark.parametrize("asp", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_example_compiles_and_agrees(asp: Path) -> None:
    if _has_holes(asp):
        pytest.skip("has holes: emit refuses it (test_example_emits_or_is_refused)")
    policy, _ = load_policy(asp)
    name = asp.stem.replace("-", "_")
    py = load_module(emit_python(policy, name=name), name)
    by_name = step_function_from_file(asp)
    with tempfile.TemporaryDirectory() as tmp:
        check_compiles(policy, name, Path(tmp))
        c = CPolicy(policy, name, Path(tmp))
        cases = [(a, s) for s in hallway_states(policy.domain, constants(policy), 400, seed=len(asp.stem))
                 for a in policy.domain.actions]
        cases += list(_demo_states(policy))
        for current, state in cases:
            want = interp.step(policy, current, state)
            assert py.step(current, state).value == want, (current, state)
            assert by_name(current, state) == want, (current, state)
            assert c.step(current, state) == want, (current, state)
