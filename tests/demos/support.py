"""Example sets and hypothesis strategies shared by the demonstration tests."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
from hypothesis import strategies as st
from mcap.writer import Writer

from idipsc.demos.examples import Examples
from idipsc.demos.schema import FORMAT, SCHEMA_NAME, TOPIC, schema_bytes
from idipsc.domain import SOCNAV, Domain, InputKind, InputSpec
from idipsc.units import Dim

# The pips data is bundled in the repository (tests/data/pips, MIT, origin in its README).
PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"


def socnav_examples(n: int, seed: int = 0, episodes: int = 3) -> Examples:
    """Plausible socnav demonstrations: episodes of smooth motion, actions in runs with rare switches."""
    rng = np.random.default_rng(seed)
    inputs: dict[str, np.ndarray] = {}
    for s in SOCNAV.inputs:
        if s.kind == "bool":
            inputs[s.name] = rng.random((n, *s.shape)) < 0.7
        else:
            inputs[s.name] = np.cumsum(rng.normal(0, 0.1, (n, *s.shape)), axis=0) + rng.normal(0, 3, s.shape)
    inputs["human_pos"][~inputs["human_present"]] = (100.0, 0.0)
    inputs["human_vel"][~inputs["human_present"]] = 0.0
    episode = np.sort(rng.integers(0, episodes, n)).astype(np.int64)
    nxt = np.repeat(rng.integers(0, 4, n // 20 + 1), 20)[:n].astype(np.int64)
    prev = np.r_[nxt[:1], nxt[:-1]]
    t = np.arange(n) * 0.1
    sources = tuple("oracle:nice" if e % 2 else "user" for e in episode)
    return Examples(SOCNAV, inputs, prev, nxt, episode, t, np.ones(n), sources)


def demo_mcap(path: Path, payloads: list[bytes], *, domain: Domain = SOCNAV, fmt: str = FORMAT,
              topic: str = TOPIC, metadata: bool = True) -> Path:
    """An MCAP file with the given raw message bodies on the demo channel (for bad-input tests)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        if metadata:
            w.add_metadata("idips", {"format": fmt, "domain": domain.name})
        sid = w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(domain))
        cid = w.register_channel(topic, "json", sid)
        for i, p in enumerate(payloads):
            w.add_message(cid, log_time=i * 100_000_000, data=p, publish_time=i * 100_000_000)
        w.finish()
    return path


def good_body(i: int = 0, **changes: object) -> dict[str, object]:
    """A valid socnav message body; `changes` replace top-level keys or (as state_X) state entries."""
    state: dict[str, object] = {
        "goal": [8.1, 0.2], "target": [1.5, 0.0], "robot_vel": [1.1, 0.0],
        "human_pos": [[2.0, 0.1], [4.0, -0.5], [100.0, 0.0]],
        "human_vel": [[-1.0, 0.0], [0.0, 0.0], [0.0, 0.0]],
        "human_present": [True, True, False], "door_open": False, "door_pos": [3.0, 0.0]}
    body: dict[str, object] = {"episode": 0, "t": 0.1 * i, "prev": "GoAlone", "next": "GoAlone",
                               "state": state}
    for k, v in changes.items():
        if k.startswith("state_"):
            if v is None:
                state.pop(k[6:])
            else:
                state[k[6:]] = v
        else:
            body[k] = v
    return body


def body_bytes(body: dict[str, object]) -> bytes:
    return json.dumps(body).encode()


# ---- hypothesis -----------------------------------------------------------------------------------

_names = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True)
_exps = st.sampled_from([Fraction(0), Fraction(0), Fraction(1), Fraction(-1), Fraction(2), Fraction(1, 2),
                         Fraction(-3, 2)])


@st.composite
def domains(draw: st.DrawFn) -> Domain:
    names = draw(st.lists(_names, min_size=1, max_size=5, unique=True))
    inputs = []
    for name in names:
        kind: InputKind = draw(st.sampled_from(["num", "vec", "bool"]))
        size = draw(st.one_of(st.none(), st.integers(1, 3)))
        dim = Dim(draw(_exps), draw(_exps), draw(_exps), draw(_exps)) if kind != "bool" else Dim()
        inputs.append(InputSpec(name, kind, dim, size))
    actions = draw(st.lists(st.from_regex(r"[A-Z][A-Za-z0-9_]{0,10}", fullmatch=True), min_size=1, max_size=5,
                            unique=True))
    return Domain(draw(_names), tuple(actions), tuple(inputs))


_finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def examples_of(draw: st.DrawFn, domain: Domain, max_n: int = 12, extras: bool = False) -> Examples:
    n = draw(st.integers(0, max_n))
    inputs: dict[str, np.ndarray] = {}
    for s in domain.inputs:
        count = int(np.prod(s.shape)) if s.shape else 1
        if s.kind == "bool":
            vals = draw(st.lists(st.booleans(), min_size=n * count, max_size=n * count))
            inputs[s.name] = np.array(vals, dtype=np.bool_).reshape(n, *s.shape)
        else:
            vals = draw(st.lists(_finite, min_size=n * count, max_size=n * count))
            inputs[s.name] = np.array(vals, dtype=np.float64).reshape(n, *s.shape)
    k = len(domain.actions)
    prev = np.array(draw(st.lists(st.integers(0, k - 1), min_size=n, max_size=n)), dtype=np.int64)
    nxt = np.array(draw(st.lists(st.integers(0, k - 1), min_size=n, max_size=n)), dtype=np.int64)
    episode = np.array(draw(st.lists(st.integers(-(2**62), 2**62), min_size=n, max_size=n)), dtype=np.int64)
    steps = draw(st.lists(st.floats(1e-3, 1e6), min_size=n, max_size=n))
    t = np.cumsum(np.array(steps, dtype=np.float64)) + draw(st.floats(-10, 10)) if n else np.zeros(0)
    weight = np.array(draw(st.lists(st.floats(1e-6, 1e6), min_size=n, max_size=n)), dtype=np.float64)
    source = tuple(draw(st.lists(st.text(max_size=12), min_size=n, max_size=n)))
    extra: tuple[dict[str, object], ...] = ()
    if extras and n:
        extra = tuple(draw(st.lists(st.dictionaries(st.from_regex(r"x_[a-z]{1,4}", fullmatch=True),
                                                    st.integers(-5, 5), max_size=2), min_size=n, max_size=n)))
    return Examples(domain, inputs, prev, nxt, episode, t, weight, source, extra)
