"""Golden files: tests/golden/NAME.asp emits exactly NAME.h, NAME.c and NAME.py, which build and agree."""

from __future__ import annotations

import importlib.util
import random
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import pytest

from idipsc import interp, ir
from idipsc.backend.c import emit_c
from idipsc.backend.python import emit_python
from idipsc.pipeline import load_policy

from .c_harness import GCC, CPolicy, check_compiles

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
PROGRAMS = sorted(GOLDEN.glob("*.asp"))


def _outputs(asp: Path) -> tuple[ir.Policy, dict[str, str]]:
    policy, _ = load_policy(asp)
    header, source = emit_c(policy, name=asp.stem)
    return policy, {".h": header, ".c": source, ".py": emit_python(policy, name=asp.stem)}


@pytest.mark.parametrize("asp", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_golden(asp: Path, update_golden: bool) -> None:
    """The emitted text equals the golden files (`pytest tests/backend --update-golden` rewrites them)."""
    _, outputs = _outputs(asp)
    stale = []
    for suffix, text in outputs.items():
        golden = asp.with_suffix(suffix)
        if update_golden:
            golden.write_text(text, encoding="utf-8")
        elif not golden.exists() or golden.read_text(encoding="utf-8") != text:
            stale.append(golden.name)
    assert not stale, f"emitted code differs from {stale}; if the change is intended, run " \
                      "`pytest tests/backend/test_golden.py --update-golden` and review the diff"


def _import(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"golden_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as a normal import would: dataclasses look the module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    return module


def _random_state(policy: ir.Policy, rng: random.Random) -> dict[str, object]:
    def one(kind: str) -> object:
        if kind == "bool":
            return rng.random() < 0.5
        if kind == "num":
            return rng.choice([0.0, -0.0, 1.0, 2.0, rng.uniform(-5, 5)])
        return [rng.uniform(-5, 5), rng.choice([0.0, rng.uniform(-5, 5)])]

    return {s.name: one(s.kind) if s.size is None else [one(s.kind) for _ in range(s.size)]
            for s in policy.domain.inputs}


@pytest.mark.skipif(GCC is None, reason="needs gcc")
@pytest.mark.parametrize("asp", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_golden_files_build_and_agree(asp: Path) -> None:
    """The golden files are real code: the C compiles strictly, the .py imports, both agree with interp."""
    policy, _ = _outputs(asp)
    if not asp.with_suffix(".py").exists():
        pytest.fail(f"{asp.with_suffix('.py').name} is missing: run pytest tests/backend --update-golden")
    module = _import(asp.with_suffix(".py"))
    rng = random.Random(asp.stem)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for suffix in (".h", ".c"):
            (work / f"{asp.stem}{suffix}").write_text(asp.with_suffix(suffix).read_text(encoding="utf-8"))
        check_compiles(policy, asp.stem, work)
        c = CPolicy(policy, asp.stem, work)
        assert [c.action_name(i) for i in range(len(policy.domain.actions))] == list(policy.domain.actions)
        assert c.action_name(len(policy.domain.actions)) == "?"
        for q in policy.params:  # the C defaults are the source's, bit for bit (-0.0 included)
            assert float(getattr(c.defaults, c.param_fields[q.name])).hex() == float(q.default or 0).hex()
        for _ in range(300):
            state = _random_state(policy, rng)
            for current in policy.domain.actions:
                want = interp.step(policy, current, state)
                assert module.step(current, state).value == want
                assert module.step(module.Action(current), state).value == want
                assert c.step(current, state) == want
