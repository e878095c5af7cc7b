"""Guard repair: one condition that sends several actions to the same target, written once as a `fn` and
tried first in each of them (`from GoAlone, Follow, Halt { to Halt when wait_for_door(); }`).

New demonstrations often show one new situation that overrides the whole policy — a closed door ahead
means halt, whatever the robot was doing. Extending each line separately (`P || ??` on GoAlone → Halt,
`P && ??` on Halt → GoAlone, …) writes that situation once per line, each copy fitted to the few examples
of its line, and a 20-atom policy comes out of a 3-atom idea. A guard is the paper's minimal change for it:
its condition is synthesized once over the examples of every source it serves.

A source's examples split three ways under a guard: where it holds and the demonstrator chose the target
(or stayed there a few lenient steps before switching to it), the guard is right; where it holds and the
policy already agreed with a different choice, it breaks the policy; everywhere else it changes nothing
that counts. Synthesis sees exactly the first two groups as positives and negatives.

The target itself as a source is a stay line written first (`from Halt { to Halt when G; … }`): while G
holds, no line can take the robot out of Halt. So its negatives are every demonstrated exit from the
target, whether the policy got that exit right or not: where G holds there, the robot cannot leave as the
demonstrator did, by any line, now or after any later repair. Counting only the exits the policy had right
let a condition that holds nearly everywhere (`goal.y > -0.05 m`) pay with the stays of a wait, and left a
robot halted for good in the hallway.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from idipsc import ir
from idipsc.analysis import vector
from idipsc.analysis.lenient import LateStays
from idipsc.demos.examples import BoolArray, Examples, FloatArray
from idipsc.synth import objective
from idipsc.synth.enumerate import FeatureSet
from idipsc.synth.predicates import SizedSearch, SynthResult, synthesize_predicate
from idipsc.synth.render import fresh_name

MAX_ATOMS = 3  # the guard's condition: the atom count is chosen by the held-out gain, up to this


@dataclass(frozen=True)
class Guard:
    """A synthesized guard: `to target when NAME()` first in each of `sources`, NAME's body `pred`."""

    target: str
    sources: tuple[str, ...]
    name: str
    pred: ir.Expr
    text: str
    params: tuple[ir.Param, ...]
    gain: float  # examples it makes agree, net, on all the demonstrations
    held_out: float  # … on episodes it was not fitted to (objective.held_out_gain)
    atoms: int
    timed_out: bool


@dataclass(frozen=True)
class _Groups:
    """Per source: where a guard to the target is right and the policy is not (pos), and where the policy
    is right and a guard would break it (neg)."""

    pos: dict[str, BoolArray]
    neg: dict[str, BoolArray]
    switches: float  # weight of the switch examples the guard serves: into the target, or out of it

    def union(self, sources: Sequence[str], mask: BoolArray | None = None) -> tuple[BoolArray, BoolArray]:
        pos = np.logical_or.reduce([self.pos[s] for s in sources])
        neg = np.logical_or.reduce([self.neg[s] for s in sources])
        return (pos, neg) if mask is None else (pos & mask, neg & mask)


def groups(policy: ir.Policy, ex: Examples, params: dict[str, float], late: LateStays, target: str,
           sources: Sequence[str]) -> _Groups:
    """The guard's positives and negatives in each source, leniently: a stay a few steps before a switch
    source → target is no error of a guard that switches there already (analysis/lenient.py)."""
    actions = policy.domain.actions
    t = actions.index(target)
    decision = vector.decide(policy, ex, params)
    agrees = (decision == ex.next) | late.forgiven(decision)
    pos: dict[str, BoolArray] = {}
    neg: dict[str, BoolArray] = {}
    for s in sources:
        k = actions.index(s)
        here = ex.prev == k
        right = here & (ex.next == t)
        if k != t:
            right |= here & late(k, t)
        pos[s] = right & ~agrees
        # in the target itself, every demonstrated exit: the stay line would block it
        neg[s] = here & ~right & (agrees | (k == t))
    served = np.isin(ex.prev, [actions.index(s) for s in sources]) & (ex.next != ex.prev)
    served &= (ex.next == t) | (ex.prev == t)
    return _Groups(pos, neg, float(ex.weight[served].sum()))


def _net(h: BoolArray, pos: BoolArray, neg: BoolArray, w: FloatArray) -> float:
    return float(w[pos & h].sum()) - float(w[neg & h].sum())


def _values(res: SynthResult, ex: Examples) -> BoolArray:
    params = {p.name: p.default for p in res.params if p.default is not None}
    return np.asarray(vector.eval_expr(res.pred, ex, params), dtype=np.bool_)


def _topic(pred: ir.Expr) -> str:
    """The word most of the condition's inputs start with (`door_open`, `door_pos` → `door`), else ''."""
    words = [x.name.split("_")[0] for x in ir.walk(pred) if isinstance(x, ir.InputRef)]
    if not words:
        return ""
    best = max(sorted(set(words)), key=words.count)
    return best if words.count(best) * 2 > len(words) else ""


def snake(name: str) -> str:
    """`GoAlone` → `go_alone`: identifiers made from action names."""
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def find(
    policy: ir.Policy,
    ex: Examples,
    params: dict[str, float],
    late: LateStays,
    features: FeatureSet,
    target: str,
    sources: Sequence[str],
    *,
    taken: frozenset[str],
    deadline: float | None = None,
    jobs: int = 1,
) -> Guard | None:
    """The guard to `target` over `sources` that pays for its atoms on held-out episodes, or None.

    Its size is chosen by the held-out gain less the atoms' price (objective.py), then its condition is
    fitted on every example, and each source keeps the guard only where it gains there. With a single
    episode there is nothing to hold out, and no guard is proposed.
    """
    g = groups(policy, ex, params, late, target, sources)
    w = ex.weight
    price = objective.atom_price(g.switches)
    all_pos, _ = g.union(sources)
    if float(w[all_pos].sum()) < price:
        return None  # too little to explain for even one atom
    prefix = snake(target)
    folds = objective.episode_folds(ex.episode)
    if not folds:
        return None  # one episode: a guard overrides whole actions, and nothing could show it generalizes

    # one search per fold, read at each size in turn (predicates.SizedSearch): sizes share their stages
    searches: dict[bytes, SizedSearch] = {}

    def synth(train: BoolArray, atoms: int) -> SynthResult:
        key = np.packbits(train).tobytes()
        if key not in searches:
            pos, neg = g.union(sources, train)
            searches[key] = SizedSearch(features, pos, neg, w, param_prefix=prefix, taken_names=taken,
                                        deadline=deadline, jobs=jobs)
        return searches[key].best(atoms)

    def value(atoms: int) -> float:
        def fit(train: BoolArray) -> Callable[[BoolArray], float] | None:
            res = synth(train, atoms)
            if ir.const_bool(res.pred) is not None:
                return None
            h = _values(res, ex)
            kept = [s for s in sources if _net(h & train, g.pos[s], g.neg[s], w) > 0]
            return lambda test: sum(_net(h & test, g.pos[s], g.neg[s], w) for s in kept)

        return objective.held_out_gain(fit, folds)

    # Grow the condition while an atom more still pays on held-out episodes.
    try:
        best_value, size = value(1) - price, 1
        for n in range(2, MAX_ATOMS + 1):
            v = value(n) - price * n
            if v <= best_value:
                break
            best_value, size = v, n
    finally:
        for search in searches.values():
            search.close()
    if best_value < 0:
        return None
    pos, neg = g.union(sources)
    res = synthesize_predicate(features, pos, neg, w, max_atoms=size, param_prefix=prefix, taken_names=taken,
                               deadline=deadline, jobs=jobs)
    if ir.const_bool(res.pred) is not None:
        return None
    h = _values(res, ex)
    kept = tuple(s for s in sources if _net(h, g.pos[s], g.neg[s], w) >= objective.MIN_ATOM_PRICE)
    gain = sum(_net(h, g.pos[s], g.neg[s], w) for s in kept)
    atoms = ir.atom_count(res.pred)
    if len(kept) < 2 or not objective.pays(gain, atoms, g.switches):
        return None  # a guard of one source is a new line of it, which add_missing writes plainly
    topic = _topic(res.pred)
    name = fresh_name(f"{prefix}_for_{topic}" if topic else f"{prefix}_first", taken)
    return Guard(target, kept, name, res.pred, res.text, res.params, gain, best_value + price * size, atoms,
                 res.timed_out)


def with_guard(policy: ir.Policy, guard: Guard, path: str, after: int = 0) -> ir.Policy:
    """The policy with the guard's line first among each of its sources' lines of `path`, after the first
    `after` lines there (earlier guards'): the IR the edit compiles to, a new block before the file's first
    `from` block that is not an earlier guard's."""
    first = next((i for i, r in enumerate(policy.rules) if r.span.file == path), len(policy.rules)) + after
    new = tuple(ir.Rule(s, guard.target, guard.pred, 0) for s in guard.sources)
    rules = (*policy.rules[:first], *new, *policy.rules[first:])
    return replace(policy, params=policy.params + guard.params, rules=rules)


def own_sources(policy: ir.Policy, path: str) -> tuple[str, ...]:
    """Actions whose every line is in `path`: a guard written there comes first among their lines."""
    return tuple(a for a in policy.domain.actions if all(r.span.file == path for r in policy.rules_from(a)))


__all__ = ["Guard", "find", "groups", "own_sources", "snake", "with_guard"]
