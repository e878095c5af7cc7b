"""A filled sketch keeps the sketch's properties: fill, verify, learn from each counterexample, fill again.

A sketch's `property` lines are requirements on every way of filling its holes, as `repair` holds a policy
to the properties it starts with proved. No fill exists before the holes are filled, so the check comes
after: the fill is verified (idipsc.verify), and each counterexample becomes demonstrations labelled with
the action the property demands there (verify.demos, as `verify --counterexamples` writes them), weighed
so that satisfying them outweighs every demonstration; the holes are then filled again from all of it.
This is counterexample-guided synthesis, bounded by MAX_ROUNDS: a sketch whose lines cannot keep a
property (say, its `??` cannot see the input the property is about) ends with that property named, and
the command refuses the fill.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from idipsc.demos.examples import Examples, concat
from idipsc.pipeline import Compilation, compile_file
from idipsc.synth import ldips
from idipsc.synth.enumerate import FeatureSet

# Fills tried after the first: each round adds a counterexample and its edges per violated property, and a
# threshold a property pins usually settles in one or two; past four the sketch cannot keep it.
MAX_ROUNDS = 4


@dataclass(frozen=True)
class KeptFill:
    """The last fill, the properties it still breaks (violated; [] when it keeps them all), those that are
    unknown (the solver's limit), and a note per round of counterexamples learned from."""

    output: ldips.SynthOutput
    violated: tuple[str, ...]
    unknown: tuple[str, ...]
    notes: tuple[str, ...]


def fill_keeping_properties(comp: Compilation, text: str, examples: Examples,
                            features_of: Callable[[Examples], FeatureSet], opts: ldips.Options) -> KeptFill:
    """Fill the sketch `comp` (its source `text`) from `examples`; while the fill violates a property of
    the sketch, add the counterexamples as demonstrations and fill again. Without properties: one fill."""
    from idipsc.verify.demos import counterexample_demos  # z3's prover only for sketches with properties
    from idipsc.verify.prove import check_policy

    assert comp.policy is not None
    learned = examples
    features = features_of(examples)
    notes: list[str] = []
    for round_ in range(MAX_ROUNDS + 1):
        out = ldips.fill_sketch(comp, text, learned, features, opts)
        if not comp.policy.properties:
            return KeptFill(out, (), (), ())
        filled = compile_file(comp.path, text=out.text)
        if not filled.ok or filled.policy is None:
            return KeptFill(out, (), (), tuple(notes))  # the caller reports a fill that does not check
        outcomes = check_policy(filled.policy)
        violated = [o for o in outcomes if o.status == "violated"]
        unknown = tuple(o.prop.name for o in outcomes if o.status == "unknown")
        if not violated:
            return KeptFill(out, (), unknown, tuple(notes))
        cex, _ = counterexample_demos(filled.policy, violated)
        names = tuple(o.prop.name for o in violated)
        if len(cex) == 0 or round_ == MAX_ROUNDS:
            return KeptFill(out, names, unknown, tuple(notes))
        # Each counterexample outweighs all demonstrations together: the property is a requirement.
        heavy = float(learned.weight.sum()) + 1.0
        learned = concat([learned, replace(cex, weight=np.full(len(cex), heavy))])
        features = features_of(learned)
        notes.append(f"the fill violates {', '.join(names)}: learned from {len(cex)} counterexample "
                     f"state{'s' if len(cex) != 1 else ''}, filling again")
    raise AssertionError("unreachable: the last round returns")


__all__ = ["MAX_ROUNDS", "KeptFill", "fill_keeping_properties"]
