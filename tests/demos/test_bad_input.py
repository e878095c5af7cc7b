"""Every bad input of DEMOS.md: one diagnostic, exit 3 through the real CLI, no traceback, no file written."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc.cli import main
from idipsc.demos.jsonl import read_jsonl, write_jsonl
from idipsc.demos.load import load_demos
from idipsc.demos.mcap_format import mcap_bytes, read_mcap, write_mcap
from idipsc.demos.validate import kept_count
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import SOCNAV, Domain, InputSpec

from .support import PIPS, body_bytes, demo_mcap, good_body, socnav_examples

OTHER = Domain("other", ("A", "B"), (InputSpec("x", "num"),))


def _mcap(tmp: Path, n: int = 200, compression: str = "zstd") -> Path:
    write_mcap(tmp / "good.mcap", socnav_examples(n, seed=7), compression=compression)
    return tmp / "good.mcap"


def _bodies(tmp: Path, bad: dict[str, object] | bytes, at: int = 3, n: int = 6,
            name: str = "bad.mcap") -> Path:
    payloads = [body_bytes(good_body(i)) for i in range(n)]
    payloads[at] = bad if isinstance(bad, bytes) else body_bytes(bad)
    return demo_mcap(tmp / name, payloads)


def _jsonl(tmp: Path, bad_line: str, at: int = 2) -> Path:
    lines = [json.dumps(good_body(i)) for i in range(5)]
    lines[at] = bad_line
    (tmp / "bad.jsonl").write_text("\n".join(lines) + "\n")
    return tmp / "bad.jsonl"


def _truncate(tmp: Path) -> Path:
    data = _mcap(tmp).read_bytes()
    (tmp / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    return tmp / "cut.mcap"


def _flip(tmp: Path) -> Path:
    data = bytearray(_mcap(tmp).read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside the first chunk's compressed data
    (tmp / "flip.mcap").write_bytes(bytes(data))
    return tmp / "flip.mcap"


def _magic(tmp: Path) -> Path:
    data = bytearray(_mcap(tmp).read_bytes())
    data[1:5] = b"PCAM"
    (tmp / "magic.mcap").write_bytes(bytes(data))
    return tmp / "magic.mcap"


CASES: dict[str, tuple[Callable[[Path], Path], str, str]] = {
    # name: (make the file, expected code, words the message must contain)
    "truncated": (_truncate, "bad-demos", "truncated"),
    "flipped bytes": (_flip, "bad-demos", "corrupt"),
    "bad magic": (_magic, "bad-demos", "not an MCAP file"),
    "text file": (lambda t: (t / "x.mcap").write_text("hello") and t / "x.mcap", "bad-demos", "not an MCAP"),
    "wrong version": (lambda t: demo_mcap(t / "v.mcap", [body_bytes(good_body())], fmt="idips.demo/2"),
                      "bad-demos", "idips.demo/2"),
    "no metadata": (lambda t: demo_mcap(t / "m.mcap", [body_bytes(good_body())], metadata=False),
                    "bad-demos", "metadata"),
    "no demo channel": (lambda t: demo_mcap(t / "c.mcap", [body_bytes(good_body())], topic="/other"),
                        "bad-demos", "/idips/demo"),
    "bad json": (lambda t: _bodies(t, b'{"episode": 0, "t": 0.3, "prev": "GoAlone",'), "bad-demos", "JSON"),
    "deep json": (lambda t: _bodies(t, b"[" * 100_000 + b"]" * 100_000), "bad-demos", "JSON"),
    "missing input": (lambda t: _bodies(t, good_body(3, state_door_pos=None)), "bad-demos", "door_pos"),
    "wrong shape": (lambda t: _bodies(t, good_body(3, state_human_pos=[[1.0, 2.0]])), "bad-demos",
                    "human_pos"),
    "bool as number": (lambda t: _bodies(t, good_body(3, state_door_open=1)), "bad-demos", "door_open"),
    "unknown action": (lambda t: _bodies(t, good_body(3, next="Run")), "bad-demos", "'Run'"),
    "nan": (lambda t: _bodies(t, good_body(3, state_goal=[math.nan, 0.0])), "bad-demos", "not finite"),
    "infinity": (lambda t: _bodies(t, good_body(3, weight=math.inf)), "bad-demos", "weight"),
    "time backwards": (lambda t: _bodies(t, good_body(1)), "bad-demos", "not after"),
    "jsonl bad json": (lambda t: _jsonl(t, '{"prev": "GoAlone"'), "bad-demos", "JSON"),
    "jsonl nan": (lambda t: _jsonl(t, json.dumps(good_body(2, state_goal=[math.nan, 0.0]))), "bad-demos",
                  "not finite"),
    "jsonl unknown action": (lambda t: _jsonl(t, json.dumps(good_body(2, prev="Fly"))), "bad-demos", "'Fly'"),
    "pips not a list": (lambda t: (t / "p.json").write_text('{"a": 1}') and t / "p.json", "bad-demos",
                        "list of timestep"),
    "unknown extension": (lambda t: (t / "d.csv").write_text("a,b") and t / "d.csv", "bad-demos",
                          "unknown demonstration format"),
    "missing file": (lambda t: t / "nope.mcap", "bad-demos", "cannot read"),
}


def _run(args: list[str]) -> tuple[int, str]:
    result = CliRunner().invoke(main, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.stderr


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_one_diagnostic_exit_3(tmp_path: Path, case: str) -> None:
    make, code, words = CASES[case]
    path = make(tmp_path)
    out = tmp_path / "out.mcap"
    # Header-less JSON lines read without a policy infer their domain (any action name is then known).
    domains = [["--domain", "socnav"]] + ([] if case.startswith("jsonl") else [[]])
    runs = [[*cmd, *d] for d in domains for cmd in (["demos", "info", str(path)],
                                                     ["demos", "convert", str(path), str(out)])]
    for args in runs:
        status, err = _run(args)
        assert status == 3, (case, err)
        assert err.count("error[") == 1 and f"error[{code}]" in err, err
        assert words in err, err
        assert "Traceback" not in err and str(path) in err
        assert not out.exists() and not list(tmp_path.glob(".out.mcap.*"))


def test_message_location_is_named(tmp_path: Path) -> None:
    path = _bodies(tmp_path, good_body(3, episode=2, t=3.1, next="Run"), n=6)
    with pytest.raises(InputFileError) as info:
        read_mcap(path)
    (diag,) = info.value.diagnostics
    assert diag.location == f"{path}: message 4 (episode 2, t=3.1)" and diag.span is None
    assert diag.notes and "GoAlone" in diag.notes[0]  # how to fix it: the actions there are


def test_wrong_domain_is_a_domain_mismatch(tmp_path: Path) -> None:
    path = _mcap(tmp_path, 20)
    with pytest.raises(InputFileError) as info:
        read_mcap(path, OTHER)
    assert info.value.diagnostics[0].code == "domain-mismatch"
    status, err = _run(["demos", "info", "--domain", "socnav", str(PIPS / "examples" / "del_1.json")])
    assert status == 3 and err.count("error[domain-mismatch]") == 1, err


def test_salvage_keeps_what_comes_before(tmp_path: Path) -> None:
    path = _bodies(tmp_path, good_body(5, next="Run"), at=5, n=9)
    notes: list[Diagnostic] = []
    ex = read_mcap(path, salvage=True, notes=notes)
    assert len(ex) == 5 and len(notes) == 1 and kept_count(notes[0]) == 5
    status, err = _run(["demos", "convert", "--salvage", str(path), str(tmp_path / "kept.jsonl")])
    assert status == 0 and "kept 5 examples" in err
    assert len(read_jsonl(tmp_path / "kept.jsonl")) == 5


def test_salvage_of_a_truncated_file(tmp_path: Path) -> None:
    full = socnav_examples(20000, seed=8)
    data = mcap_bytes(full)
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    notes: list[Diagnostic] = []
    ex = read_mcap(tmp_path / "cut.mcap", salvage=True, notes=notes)
    assert 0 < len(ex) < len(full) and kept_count(notes[0]) == len(ex)
    assert ex.equals(full.subset(range(len(ex))))
    with pytest.raises(InputFileError):
        read_mcap(tmp_path / "cut.mcap")


def test_convert_failure_keeps_the_old_output(tmp_path: Path) -> None:
    out = tmp_path / "out.jsonl"
    out.write_text("old\n")
    status, _ = _run(["demos", "convert", str(_truncate(tmp_path)), str(out)])
    assert status == 3 and out.read_text() == "old\n"


# ---- fuzzing: random damage only ever gives InputFileError ----------------------------------------

_fuzz = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _mutate(data: bytes, edits: list[tuple[int, int, int]]) -> bytes:
    out = bytearray(data)
    for kind, pos, value in edits:
        if not out:
            break
        p = pos % len(out)
        if kind == 0:
            out[p] = value
        elif kind == 1:
            out.insert(p, value)
        elif kind == 2:
            del out[p]
        else:
            del out[p:]
    return bytes(out)


_edits = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.integers(0, 255)),
                  min_size=1, max_size=4)
_SMALL = socnav_examples(60, seed=9)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@given(edits=_edits, salvage=st.booleans())
@_fuzz
def test_fuzz_mcap(tmp_path: Path, compression: str, edits: list[tuple[int, int, int]],
                   salvage: bool) -> None:
    path = tmp_path / "f.mcap"
    path.write_bytes(_mutate(mcap_bytes(_SMALL, compression=compression), edits))
    try:
        read_mcap(path, salvage=salvage)
        read_mcap(path, SOCNAV, salvage=salvage)
    except InputFileError as exc:
        assert len(exc.diagnostics) == 1


@given(edits=_edits, salvage=st.booleans())
@_fuzz
def test_fuzz_jsonl(tmp_path: Path, edits: list[tuple[int, int, int]], salvage: bool) -> None:
    write_jsonl(tmp_path / "g.jsonl", _SMALL)
    path = tmp_path / "f.jsonl"
    path.write_bytes(_mutate((tmp_path / "g.jsonl").read_bytes(), edits))
    for domain in (None, SOCNAV):
        try:
            load_demos(path, domain, salvage=salvage)
        except InputFileError as exc:
            assert len(exc.diagnostics) == 1
