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

Switch scores (`switches`: per transition and overall, demonstrated switches caught and predicted
switches right within ±k steps) count switches the way a robot makes them: the policy is replayed from
every demonstrated switch (each stretch of one demonstrated action starts in that action, and runs on k
steps past its end so that a line reacting a little late still catches the switch). Open loop, a condition
that holds for twenty steps counts as twenty predicted switches, and no late reaction can be seen; one
replay of the whole episode hides every later line behind the first switch it misses (a robot that never
stopped is never seen to start following). The replay from each switch counts one switch per reaction and
judges each line on the stretches where the demonstrator gave it something to do.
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
class SwitchScore:
    """Switches of one kind a → b, replayed from every demonstrated switch (module docstring), within ±window."""

    source: str
    target: str
    demonstrated: int  # demonstrated switches a → b
    caught: int  # of those, matched by a predicted a → b within ±window steps of the same episode
    predicted: int  # switches a → b the policy makes
    right: int  # of those, matched by a demonstrated a → b within ±window steps

    def to_json(self) -> dict[str, object]:
        return {"from": self.source, "to": self.target, "demonstrated": self.demonstrated, "caught": self.caught,
                "predicted": self.predicted, "right": self.right}


@dataclass(frozen=True)
class SwitchScores:
    """Every kind of switch demonstrated or predicted (domain order), and the totals."""

    window: int
    transitions: tuple[SwitchScore, ...]

    @property
    def demonstrated(self) -> int:
        return sum(t.demonstrated for t in self.transitions)

    @property
    def caught(self) -> int:
        return sum(t.caught for t in self.transitions)

    @property
    def predicted(self) -> int:
        return sum(t.predicted for t in self.transitions)

    @property
    def right(self) -> int:
        return sum(t.right for t in self.transitions)

    def to_json(self) -> dict[str, object]:
        return {"window": self.window, "replay": SWITCH_REPLAY, "demonstrated": self.demonstrated,
                "caught": self.caught, "predicted": self.predicted, "right": self.right,
                "transitions": [t.to_json() for t in self.transitions]}


# How the switch scores replay the policy (reports name it): see the module docstring.
SWITCH_REPLAY = "from each demonstrated switch"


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
    switches: SwitchScores = field(default_factory=lambda: SwitchScores(3, ()))  # replayed from each switch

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
            "switches": self.switches.to_json(),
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


@dataclass(frozen=True, eq=False)
class Segments:
    """Stretches of one demonstrated action, in episode order (`EpisodeOrder.order` positions): first and
    last position, that action, the action chosen at the last step, and the last position of the run the
    stretch lies in. A run is a stretch of examples that continue each other (each one's previous action
    is the one chosen just before, in the same episode): a recording is one run per episode, examples
    drawn one by one are runs of their own, and nothing is replayed or matched across two runs."""

    start: IntArray
    end: IntArray
    action: IntArray
    next: IntArray  # == action where the run ends without a switch
    run_end: IntArray
    run_start: IntArray  # per position: the first position of its run

    @property
    def switches(self) -> BoolArray:
        out: BoolArray = self.next != self.action
        return out


def demo_segments(examples: Examples, eo: EpisodeOrder) -> Segments:
    """The demonstration cut into stretches of one action: at every switch, and where a run starts."""
    n = len(examples)
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return Segments(empty, empty, empty, empty, empty, empty)
    prev, nxt = examples.prev[eo.order], examples.next[eo.order]
    run = np.ones(n, dtype=np.bool_)
    run[1:] = (eo.step[1:] == 0) | (prev[1:] != nxt[:-1])
    first = run.copy()
    first[1:] |= (prev[1:] != prev[:-1]) | (nxt[:-1] != prev[:-1])
    start = np.flatnonzero(first).astype(np.int64)
    end = np.append(start[1:] - 1, n - 1).astype(np.int64)
    heads = np.flatnonzero(run)
    last = np.append(heads[1:] - 1, n - 1)
    run_end = last[np.searchsorted(heads, start, side="right") - 1].astype(np.int64)
    run_start = np.maximum.accumulate(np.where(run, np.arange(n), 0)).astype(np.int64)
    return Segments(start, end, prev[start].astype(np.int64), nxt[end].astype(np.int64), run_end, run_start)


def _segment_order(eo: EpisodeOrder, seg: Segments) -> EpisodeOrder:
    """The episode order with every segment as an episode of its own (what the replay from each switch runs)."""
    n = len(eo.order)
    start = np.repeat(seg.start, seg.end - seg.start + 1)
    return EpisodeOrder(eo.order, np.arange(n, dtype=np.int64) - start, start)


def replay_switches(table: npt.NDArray[np.int16], examples: Examples, eo: EpisodeOrder, window: int,
                    seg: Segments | None = None) -> tuple[IntArray, IntArray, IntArray]:
    """The switches the policy makes replayed from each demonstrated switch: (from, to, position in episode
    order), one row per switch. `table` is `transition_table` in example order.

    Each segment starts in its demonstrated action; inside it every change of the replayed action is a
    switch. A segment ending in a demonstrated switch runs on up to `window` steps (within its run) while
    the replay is still in the segment's action, and the first switch there counts too (a late reaction).
    """
    n = len(examples)
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    seg = demo_segments(examples, eo) if seg is None else seg
    tab = table[eo.order]
    picked = _replay(tab, _segment_order(eo, seg), examples.prev[eo.order])
    before = np.empty(n, dtype=np.int64)
    before[1:] = picked[:-1]
    before[seg.start] = seg.action
    inside = np.flatnonzero(picked != before)
    froms, tos, where = [before[inside]], [picked[inside]], [inside]
    # late reactions: segments that end in a switch with the replay still in their action
    still = seg.switches & (picked[seg.end] == seg.action)
    ends, acts = seg.end[still], seg.action[still]
    limit = seg.run_end[still]
    for d in range(1, window + 1):
        pos = ends + d
        ok = pos <= limit
        ends, acts, limit, pos = ends[ok], acts[ok], limit[ok], pos[ok]
        nxt = tab[pos, acts].astype(np.int64)
        moved = nxt != acts
        froms.append(acts[moved])
        tos.append(nxt[moved])
        where.append(pos[moved])
        ends, acts, limit = ends[~moved], acts[~moved], limit[~moved]
    return np.concatenate(froms), np.concatenate(tos), np.concatenate(where)


def switch_scores(policy: ir.Policy, examples: Examples, values: Mapping[int, BoolArray], window: int,
                  eo: EpisodeOrder | None = None) -> SwitchScores:
    """Demonstrated switches caught and predicted switches right, per kind a → b, replayed from each
    demonstrated switch (module docstring), matched within ±window steps of the same episode."""
    eo = episode_order(examples) if eo is None else eo
    k = len(policy.domain.actions)
    table = transition_table(policy, values, len(examples))
    seg = demo_segments(examples, eo)
    p_from, p_to, p_pos = replay_switches(table, examples, eo, window, seg)
    prev, nxt = examples.prev[eo.order], examples.next[eo.order]
    d_pos = np.flatnonzero(prev != nxt)
    d_from, d_to = prev[d_pos], nxt[d_pos]
    # one integer key per (run, kind, step): keys of different groups differ by more than 2·window
    step = np.arange(len(eo.step), dtype=np.int64) - seg.run_start
    span = int(step.max()) + 2 * window + 2 if len(step) else 1
    key_d = ((seg.run_start[d_pos] * k + d_from) * k + d_to) * span + step[d_pos]
    key_p = ((seg.run_start[p_pos] * k + p_from) * k + p_to) * span + step[p_pos]
    caught, right = _switch_match(key_d, key_p, window), _switch_match(key_p, key_d, window)
    out: list[SwitchScore] = []
    actions = policy.domain.actions
    for a in range(k):
        for b in range(k):
            dm, pm = (d_from == a) & (d_to == b), (p_from == a) & (p_to == b)
            if a != b and (dm.any() or pm.any()):
                out.append(SwitchScore(actions[a], actions[b], int(dm.sum()), int((caught & dm).sum()),
                                       int(pm.sum()), int((right & pm).sum())))
    return SwitchScores(window, tuple(out))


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
    picked = np.empty(n, dtype=np.int64)
    picked[eo.order] = _replay(table, eo, examples.prev[eo.order], method)
    return picked


def _replay(table: npt.NDArray[np.int16], eo: EpisodeOrder, first: IntArray,
            method: Literal["auto", "step", "doubling"] = "auto") -> IntArray:
    """The replayed action at every position of episode order (`table` and `first` in that order too)."""
    n = len(eo.step)
    longest = int(eo.step.max()) + 1
    episodes = int((eo.step == 0).sum())
    # rough costs on the project's machines: ~15 µs per Python step plus ~10 ns per running episode,
    # against ~45 ns per example and action in each doubling pass
    by_step = longest * (15e-6 + 10e-9 * episodes)
    by_doubling = math.ceil(math.log2(longest)) * n * table.shape[1] * 45e-9 if longest > 1 else 0.0
    if method == "auto":
        method = "step" if by_step <= by_doubling else "doubling"
    replay = _replay_by_step if method == "step" else _replay_by_doubling
    return replay(table, eo, first)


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
    switches = switch_scores(policy, examples, values, tolerance, eo)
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
        switches=switches,
    )


__all__ = ["CORRECTIONS_MIN_SCORE", "MIN_SCORE", "ROUND_MIN_SCORE", "SWITCH_REPLAY", "EpisodeOrder", "Localization",
           "MissingTransition", "Segments", "SwitchScore", "SwitchScores", "TransitionScore", "closed_loop_actions",
           "demo_segments", "episode_order", "localize", "reach_masks", "replay_switches", "switch_scores"]
