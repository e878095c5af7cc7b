"""Fault localization: how well each transition predicate of a policy agrees with demonstrations.

For every `to` line (an `ir.Rule`: source action, target, predicate) we count, over the examples that
*reach* the line, its positives (the demonstrator went source → target) and negatives (it did something
else), and among them the false positives (the predicate holds on a negative) and false negatives (it fails
on a positive). An example reaches a line when its previous action is the line's source and no earlier line
of that source holds on it: with first-match semantics the later lines never see the examples an earlier
line takes, so an error is charged to the line that actually decided. A positive that this line misses but
a later line to the same target takes is not counted as this line's false negative (the policy is right).

Beside the per-line table, a `Localization` gives the scores DEMOS.md asks of every report: satisfaction
(open loop), the "always stay" baseline, transition recall and precision within ±k steps, and the closed
loop replay; and the demonstrated switches a1 → a2 that no line of the policy can make (what repair adds).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis.episodes import EpisodeOrder, episode_order
from idipsc.analysis.lenient import LateStays
from idipsc.analysis.vector import decide_from, rule_values, transition_table
from idipsc.demos.examples import BoolArray, Examples, FloatArray, IntArray

# A line that misses at least this many of its switches, and more than it makes, is faulty whatever its score.
MIN_MISSES = 3
# A line scoring below this on demonstrations is faulty (the paper's minScore).
MIN_SCORE = 0.9
# ... in the repairs of the paper's iterate step, which add corrections of the deployed policy to the first
# demonstrations: the steps the policy drove itself agree with it by construction, so they lift every line's
# score. In the door experiment the correction episodes, nearly all such steps, are 45% of the examples of
# the first round's repair and 63% of the second's, so a line at MIN_SCORE on the demonstrator's own
# demonstrations scores about 0.945 and 0.963 over all.
# Over five demonstration series (README; bench/bench_door_series.py --round-min-score) mean door success
# against MIN_SCORE: NiceDoor-I 89.7% → 92.9%, GreedyDoor-I 92.2% → 92.5%; 0.99 over three: 93.0%, 88.5%.
ROUND_MIN_SCORE = 0.95
# ... and on corrections alone (`idipsc teach`), where nearly every step is the policy's own, so only the
# corrections can lower a line's score and a few of them among hundreds of such steps must count.
CORRECTIONS_MIN_SCORE = 0.99


@dataclass(frozen=True)
class TransitionScore:
    """One `to` line's agreement with the examples that reach it (counts are numbers of examples)."""

    source: str
    target: str
    line: int
    rule_index: int
    positives: int
    negatives: int
    false_positives: int
    false_negatives: int
    score: float  # weighted share of reached examples on which the line is right; 1.0 if none reach it
    faulty: bool
    false_positive_examples: IntArray = field(repr=False, compare=False)
    false_negative_examples: IntArray = field(repr=False, compare=False)

    def to_json(self) -> dict[str, object]:
        return {"from": self.source, "to": self.target, "line": self.line, "positives": self.positives,
                "negatives": self.negatives, "false_positives": self.false_positives,
                "false_negatives": self.false_negatives, "score": self.score, "faulty": self.faulty}


@dataclass(frozen=True)
class MissingTransition:
    """A demonstrated switch source → target (target ≠ source) for which the policy has no `to` line."""

    source: str
    target: str
    count: int

    def to_json(self) -> dict[str, object]:
        return {"from": self.source, "to": self.target, "count": self.count}


@dataclass(frozen=True)
class Localization:
    satisfaction: float  # weighted share of examples where the policy picks the demonstrated next action
    examples: int
    transitions: tuple[TransitionScore, ...]
    unexplained: int  # examples whose demonstrated switch no line of the policy can make
    missing: tuple[MissingTransition, ...]
    baseline_stay: float
    transition_recall: float
    transition_precision: float
    closed_loop: float
    demonstrated_switches: int
    caught_switches: int
    policy_switches: int
    matched_policy_switches: int
    tolerance: int
    min_score: float
    lenient_satisfaction: float  # satisfaction that forgives switching up to `leniency` steps early
    leniency: int

    @property
    def faulty(self) -> tuple[TransitionScore, ...]:
        return tuple(t for t in self.transitions if t.faulty)

    def to_json(self) -> dict[str, object]:
        return {
            "satisfaction": self.satisfaction,
            "examples": self.examples,
            "transitions": [t.to_json() for t in self.transitions],
            "unexplained": self.unexplained,
            "missing": [m.to_json() for m in self.missing],
            "baseline_stay": self.baseline_stay,
            "transition_recall": self.transition_recall,
            "transition_precision": self.transition_precision,
            "closed_loop": self.closed_loop,
            "demonstrated_switches": self.demonstrated_switches,
            "caught_switches": self.caught_switches,
            "policy_switches": self.policy_switches,
            "matched_policy_switches": self.matched_policy_switches,
            "tolerance": self.tolerance,
            "min_score": self.min_score,
            "lenient_satisfaction": self.lenient_satisfaction,
            "leniency": self.leniency,
        }


def _share(mask: BoolArray, weight: FloatArray) -> float:
    """Weighted share of `mask`; 1.0 on no examples (nothing contradicts the policy)."""
    total = float(weight.sum())
    return 1.0 if total == 0.0 else float(weight[mask].sum()) / total


def reach_masks(policy: ir.Policy, examples: Examples, values: Mapping[int, BoolArray]) -> list[BoolArray]:
    """For each rule, the examples that reach it: its source is the previous action and no earlier line of
    that source holds (with first-match semantics the later lines never see what an earlier line takes)."""
    index = {a: k for k, a in enumerate(policy.domain.actions)}
    taken = {a: np.zeros(len(examples), dtype=np.bool_) for a in policy.domain.actions}
    out: list[BoolArray] = []
    for i, rule in enumerate(policy.rules):
        reach = (examples.prev == index[rule.source]) & ~taken[rule.source]
        out.append(reach)
        taken[rule.source] = taken[rule.source] | (reach & values[i])
    return out


def _line_scores(policy: ir.Policy, examples: Examples, values: Mapping[int, BoolArray], decision: IntArray,
                 min_score: float, late: LateStays) -> tuple[TransitionScore, ...]:
    index = {a: k for k, a in enumerate(policy.domain.actions)}
    out: list[TransitionScore] = []
    for i, (rule, reach) in enumerate(zip(policy.rules, reach_masks(policy, examples, values), strict=True)):
        src, tgt = index[rule.source], index[rule.target]
        holds = values[i]
        wanted = examples.next == tgt
        pos, neg = reach & wanted, reach & ~wanted & ~late(src, tgt)
        fp = neg & holds
        fn = pos & ~holds & (decision != tgt)
        w = examples.weight
        total = float(w[reach].sum())
        score = 1.0 if total == 0.0 else 1.0 - float(w[fp].sum() + w[fn].sum()) / total
        # Where stays dominate (a switch among thousands of steps), a line can score above min_score
        # while it fires wrongly more often than rightly, or misses more of its switches than it makes
        # (Nice-I halting for 3 of the door demonstrator's 40 halts scored 0.977); such a line is faulty.
        # A miss or two is no such evidence: on pips' 492-example sets every switch is demonstrated once.
        right = float(w[pos & holds].sum())
        blind = int(fn.sum()) >= MIN_MISSES and float(w[fn].sum()) > right
        misfires = float(w[fp].sum()) > right or blind
        out.append(TransitionScore(
            source=rule.source, target=rule.target, line=rule.line, rule_index=i,
            positives=int(pos.sum()), negatives=int(neg.sum()),
            false_positives=int(fp.sum()), false_negatives=int(fn.sum()),
            score=score, faulty=score < min_score or misfires,
            false_positive_examples=np.flatnonzero(fp), false_negative_examples=np.flatnonzero(fn),
        ))
    return tuple(out)


def _missing(policy: ir.Policy, examples: Examples) -> tuple[tuple[MissingTransition, ...], int]:
    actions = policy.domain.actions
    k = len(actions)
    switch = examples.prev != examples.next
    pair = examples.prev[switch] * k + examples.next[switch]
    counts = np.bincount(pair, minlength=k * k)
    have = {(r.source, r.target) for r in policy.rules}
    missing = [MissingTransition(actions[p // k], actions[p % k], int(counts[p]))
               for p in np.flatnonzero(counts) if (actions[p // k], actions[p % k]) not in have]
    missing.sort(key=lambda m: (-m.count, actions.index(m.source), actions.index(m.target)))
    return tuple(missing), sum(m.count for m in missing)


def _switch_match(a_key: IntArray, b_key: IntArray, k: int) -> BoolArray:
    """For each key in `a_key`, whether some key of `b_key` lies within ±k (keys of other groups are far)."""
    if a_key.size == 0 or b_key.size == 0:
        return np.zeros(a_key.shape, dtype=np.bool_)
    b = np.sort(b_key)
    return np.searchsorted(b, a_key + k, side="right") > np.searchsorted(b, a_key - k, side="left")


def _recall_precision(examples: Examples, eo: EpisodeOrder, decision: IntArray, k: int, n_actions: int,
                      ) -> tuple[float, float, int, int, int, int]:
    """Demonstrated switches the policy makes within ±k steps (same episode, same a1 → a2), and back."""
    order, step = eo.order, eo.step
    prev, nxt, dec = examples.prev[order], examples.next[order], decision[order]
    w = examples.weight[order]
    # One integer key per (episode, switch pair, step): two keys of different groups differ by more than
    # 2k. Episodes are numbered by their first position, so the key needs no np.unique.
    span = int(step.max()) + 2 * k + 2 if len(step) else 1
    demo = prev != nxt
    pol = prev != dec
    key_d = ((eo.start[demo] * n_actions + prev[demo]) * n_actions + nxt[demo]) * span + step[demo]
    key_p = ((eo.start[pol] * n_actions + prev[pol]) * n_actions + dec[pol]) * span + step[pol]
    caught = _switch_match(key_d, key_p, k)
    right = _switch_match(key_p, key_d, k)
    recall = 1.0 if not demo.any() else float(w[demo][caught].sum() / w[demo].sum())
    precision = 1.0 if not pol.any() else float(w[pol][right].sum() / w[pol].sum())
    return recall, precision, int(demo.sum()), int(caught.sum()), int(pol.sum()), int(right.sum())


def _replay_by_step(table: npt.NDArray[np.int16], eo: EpisodeOrder, first: IntArray) -> IntArray:
    """Step s of every episode at once: one gather per step, over the episodes still running."""
    heads = np.flatnonzero(eo.step == 0)
    lengths = np.diff(np.append(heads, len(eo.step)))
    by_length = np.argsort(-lengths, kind="stable")  # the episodes still running are a prefix
    heads, lengths = heads[by_length], lengths[by_length]
    current = first[heads].astype(np.int64)
    picked = np.empty(len(eo.step), dtype=np.int64)
    running = len(heads)
    for s in range(int(lengths[0]) if len(lengths) else 0):
        while lengths[running - 1] <= s:
            running -= 1
        idx = heads[:running] + s
        current[:running] = table[idx, current[:running]]
        picked[idx] = current[:running]
    return picked


def _replay_by_doubling(table: npt.NDArray[np.int16], eo: EpisodeOrder, first: IntArray) -> IntArray:
    """Prefix compositions of the per-step maps, log2(longest episode) passes over all examples."""
    prefix = table.copy()
    shift, longest = 1, int(eo.step.max()) + 1
    while shift < longest:
        idx = np.flatnonzero(eo.step >= shift)  # the example `shift` steps back is in the same episode
        earlier = prefix[idx - shift].astype(np.intp)
        # compose: first the earlier prefix, then this one: new[i, a] = prefix[i, earlier[i, a]]
        prefix[idx] = np.take_along_axis(prefix[idx], earlier, axis=1)
        shift *= 2
    return prefix[np.arange(len(eo.step)), first[eo.start]].astype(np.int64)


def closed_loop_actions(policy: ir.Policy, examples: Examples, values: Mapping[int, BoolArray],
                        eo: EpisodeOrder | None = None, *,
                        method: Literal["auto", "step", "doubling"] = "auto") -> IntArray:
    """The action the policy picks at every example when each episode is replayed on its own actions.

    Each episode starts from its first example's demonstrated previous action. With T[i] the map from
    the current action to the next one at example i (first-match over the rules, all actions at once),
    the action at step s of an episode is (T[s] ∘ … ∘ T[0])(start). Two vectorized ways to get it, the
    cheaper one is used: step by step over all episodes at once (one numpy gather per step: many short
    episodes), or prefix compositions by doubling (log2(longest) passes over all examples: a few long
    recordings, where stepping would loop a million times in Python).
    """
    n = len(examples)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    eo = episode_order(examples) if eo is None else eo
    table = transition_table(policy, values, n)[eo.order]
    first = examples.prev[eo.order]
    longest = int(eo.step.max()) + 1
    episodes = int((eo.step == 0).sum())
    # rough costs on the project's machines: ~15 µs per Python step plus ~10 ns per running episode,
    # against ~45 ns per example and action in each doubling pass
    by_step = longest * (15e-6 + 10e-9 * episodes)
    by_doubling = math.ceil(math.log2(longest)) * n * table.shape[1] * 45e-9 if longest > 1 else 0.0
    if method == "auto":
        method = "step" if by_step <= by_doubling else "doubling"
    replay = _replay_by_step if method == "step" else _replay_by_doubling
    picked = np.empty(n, dtype=np.int64)
    picked[eo.order] = replay(table, eo, first)
    return picked


def localize(policy: ir.Policy, examples: Examples, params: Mapping[str, float] | None = None, *,
             min_score: float = MIN_SCORE, tolerance: int = 3, leniency: int = 0) -> Localization:
    """Score every `to` line of `policy` on `examples` (which must be of the policy's domain).

    With `leniency` k > 0, the stays within k steps before a demonstrated switch a1 → a2 are not false
    positives of a line a1 → a2 (the demonstrator's reaction delay, see lenient.py), and
    `lenient_satisfaction` counts such early switches as agreeing; `satisfaction` is always the plain one.
    """
    if examples.domain.actions != policy.domain.actions:
        raise ValueError("examples and policy have different actions; load the demos against the policy")
    values = rule_values(policy, examples, params)
    decision = decide_from(policy, values, examples.prev)
    late = LateStays(examples, leniency)
    lines = _line_scores(policy, examples, values, decision, min_score, late)
    missing, unexplained = _missing(policy, examples)
    w = examples.weight
    eo = episode_order(examples)
    recall, precision, n_demo, n_caught, n_pol, n_right = _recall_precision(
        examples, eo, decision, tolerance, len(policy.domain.actions))
    closed = closed_loop_actions(policy, examples, values, eo)
    return Localization(
        satisfaction=_share(decision == examples.next, w),
        lenient_satisfaction=_share((decision == examples.next) | late.forgiven(decision), w),
        examples=len(examples),
        transitions=lines,
        unexplained=unexplained,
        missing=missing,
        baseline_stay=_share(examples.prev == examples.next, w),
        transition_recall=recall,
        transition_precision=precision,
        closed_loop=_share(closed == examples.next, w),
        demonstrated_switches=n_demo,
        caught_switches=n_caught,
        policy_switches=n_pol,
        matched_policy_switches=n_right,
        tolerance=tolerance,
        min_score=min_score,
        leniency=leniency,
    )


__all__ = ["CORRECTIONS_MIN_SCORE", "MIN_SCORE", "ROUND_MIN_SCORE", "EpisodeOrder", "Localization",
           "MissingTransition", "TransitionScore", "closed_loop_actions", "episode_order", "localize", "reach_masks"]
