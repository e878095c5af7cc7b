"""The learning steps experiments chain: record oracle demonstrations, synthesize, repair, score."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from idipsc.analysis.localize import MIN_SCORE, ROUND_MIN_SCORE, Localization, localize
from idipsc.demos.examples import Examples, concat
from idipsc.parallel import Workers
from idipsc.pipeline import compile_file
from idipsc.sim.scenarios import CONFIGURATIONS, TIME_LIMIT, Kind

if TYPE_CHECKING:
    from idipsc.synth.enumerate import FeatureSpec

Progress = Callable[[int, int], None]

# Correction round r of series s records series s + r·stride: far beyond any series a user or a benchmark
# names (experiments use seed·1000 + offset, benchmarks 100–219), so no round ever replays the episodes of
# another series, and the held-out range never meets a training range's corrections.
ROUND_SERIES_STRIDE = 1_000_000_000


@dataclass(frozen=True, slots=True)
class DemoSpec:
    """Which demonstrations: `episodes` noisy episodes of `oracle` from series `seed`, each cut at
    `time_limit` seconds; episode i is trial (7·i mod 40) + 40·(i div 40), so even a few episodes meet
    every human count (7 is prime to 40)."""

    oracle: str
    episodes: int
    seed: int
    kind: Kind = "hallway"
    time_limit: float = TIME_LIMIT

    def trials(self) -> list[int]:
        n = len(CONFIGURATIONS)
        return [(7 * i) % n + n * (i // n) for i in range(self.episodes)]


def record(spec: DemoSpec, *, progress: Progress | None = None, correct: str | None = None,
           path: str = "policy.asp", workers: Workers | None = None) -> Examples:
    """Demonstrations of a noisy oracle, recorded the paper's way by the simulator's recorder; with
    `correct` (a policy text, standing for `path`), the oracle's corrections of that policy as it drives.

    Each episode's scenario and flaws come from its trial's own generators, so these are the examples of
    one `record_examples` call (episodes numbered in order), except that each episode's `t` starts at 0;
    `workers` record them side by side, with the same result.
    """
    from idipsc.eval.trials import InterpretedPolicy
    from idipsc.sim.record import examples_from_episodes
    from idipsc.sim.record import record as record_demos

    policy = None
    if correct is not None:
        comp = compile_file(path, text=correct)
        if comp.policy is None or not comp.ok:
            raise ValueError(f"{path}: the policy to correct does not compile")
        policy = InterpretedPolicy(comp.policy)
    rec = record_demos(spec.oracle, spec.trials(), spec.seed, kind=spec.kind, time_limit=spec.time_limit,
                       policy=policy, workers=workers, progress=progress)
    source = f"oracle:{spec.oracle}"
    return concat([examples_from_episodes([e.steps], source=source)[0] for e in rec.episodes])


def synthesize(examples: Examples, *, timeout: float | None = None, jobs: int = 1) -> str:
    """A policy from scratch by LDIPS (`idipsc.synth.ldips`, as `idipsc synth` runs it)."""
    from idipsc.synth import ldips  # z3 and the synthesizer only when learning
    from idipsc.synth.enumerate import build_features

    start = time.monotonic()
    features = build_features(examples, depth=2)
    deadline = None if timeout is None else start + timeout
    opts = ldips.Options(deadline=deadline, call_timeout=timeout, jobs=jobs)
    rules, _, _ = ldips.synthesize_policy(examples, features, opts)
    source = examples.source[0] if len(examples) else "no examples"
    header = f"// synthesized by LDIPS from {len(examples)} examples ({source})\n"
    return ldips.policy_text(examples.domain, rules, header)


def repair_text(
    text: str,
    examples: Examples,
    *,
    params_only: bool = False,
    min_score: float = MIN_SCORE,
    features: FeatureSpec | None = None,
    timeout: float | None = None,
    jobs: int = 1,
    path: str = "policy.asp",
    origin: str | None = None,
) -> str:
    """IDIPS repair (`params_only`: SRTR, parameters only) of a policy text; the best text found. As
    `idipsc repair` with `--min-score` and `--features`; `origin` is the policy earlier repairs started
    from, whose conditions are kept (Options.origin)."""
    from idipsc.synth.idips import Options, repair  # z3 and the synthesizer only when learning

    opts = Options(min_score=min_score, params_only=params_only, timeout=timeout, jobs=jobs, features=features,
                   origin=origin)
    res = repair(path, text, examples, None, opts)
    return res.text


def iterate(
    text: str,
    demos: Examples,
    spec: DemoSpec,
    rounds: int,
    *,
    path: str = "policy.asp",
    timeout: float | None = None,
    jobs: int = 1,
    features: FeatureSpec | None = None,
    round_min_score: float = ROUND_MIN_SCORE,
    progress: Callable[[str], Progress | None] = lambda label: None,
    note: Callable[[str], None] = lambda text: None,
    workers: Workers | None = None,
) -> tuple[str, Examples]:
    """IDIPS repair of `text` with `demos`, then the paper's iterate step `rounds` times: deploy the policy
    in `spec`'s episodes with its oracle correcting it as it drives, then repair again with every example
    so far. Round r records the episodes of series `spec.seed + ROUND_SERIES_STRIDE·r` (on `workers`).
    Returns the last policy and every example.

    First demonstrations show the task from the demonstrator's own driving and never meet the policy's own
    mistakes (say, following someone into a closed door); corrections do. Every repair may build new
    conditions from `features` only. The first repair holds a line to MIN_SCORE, the rounds' repairs to
    `round_min_score`: their examples are partly the policy's own driving (localize.ROUND_MIN_SCORE).
    """
    base = text  # each round may drop what earlier rounds added, never what the base policy says
    text = repair_text(text, demos, features=features, timeout=timeout, jobs=jobs, path=path)
    gathered, every = [demos], demos
    for r in range(1, rounds + 1):
        round_spec = DemoSpec(spec.oracle, spec.episodes, spec.seed + ROUND_SERIES_STRIDE * r, spec.kind,
                              spec.time_limit)
        note(f"round {r}: {spec.oracle} corrects the policy in {spec.episodes} episodes …")
        gathered.append(record(round_spec, progress=progress(f"corrections {r}"), correct=text, path=path,
                               workers=workers))
        every = concat(gathered)
        note(f"round {r}: repairing again with {len(every)} examples …")
        text = repair_text(text, every, min_score=round_min_score, features=features, timeout=timeout,
                           jobs=jobs, path=path, origin=base)
    return text, every


def scores(text: str, examples: Examples, path: str = "policy.asp") -> Localization:
    """Fault localization of a policy text on demonstrations: satisfaction and DEMOS.md's other scores."""
    comp = compile_file(path, text=text)
    if comp.policy is None or not comp.ok:
        raise ValueError(
            f"{path}: the policy does not compile: " + "; ".join(d.message for d in comp.diagnostics if d.is_error)
        )
    return localize(comp.policy, examples)


def satisfaction(text: str, examples: Examples, path: str = "policy.asp") -> float:
    """Demonstration satisfaction of a policy text (open loop, weighted)."""
    return scores(text, examples, path).satisfaction
