"""`idipsc verify` end to end: output, exit codes, counterexamples as demonstrations, and repair from them."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from idipsc import interp
from idipsc.cli import main
from idipsc.demos.examples import Examples
from idipsc.demos.jsonl import read_jsonl, write_jsonl
from idipsc.domain import SOCNAV
from idipsc.pipeline import compile_file

ROOT = Path(__file__).resolve().parents[2]
DOOR = ROOT / "examples" / "door.asp"
CART = ("domain cart;\naction Cruise, Stop;\ninput gap: num[m];\nparam stop_gap: m = 2 m;\n"
        "from Cruise {\n    to Stop when gap < stop_gap;\n}\n")


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def write(tmp_path: Path, text: str, name: str = "p.asp") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def broken_door(tmp_path: Path) -> Path:
    """door.asp with its door threshold lowered to 1 m, against a property that still says 1.5 m."""
    text = DOOR.read_text(encoding="utf-8").replace("param door_stop: m = 1.5 m;", "param door_stop: m = 1.0 m;")
    text = text.replace("norm(door_pos) < door_stop;\nproperty never_passes_far",
                        "norm(door_pos) < 1.5 m;\nproperty never_passes_far")
    assert "always to Halt when !door_open && norm(door_pos) < 1.5 m;" in text
    return write(tmp_path, text, "broken.asp")


def test_proved_properties_exit_0() -> None:
    code, out, err = run("verify", str(DOOR))
    assert code == 0, err
    assert out.splitlines()[-1].endswith("door.asp: 2 properties: 2 proved, 0 violated, 0 unknown")
    assert ":24: property halts_at_door: proved" in out and err == ""


def test_a_violated_property_exits_1_with_its_counterexample(tmp_path: Path) -> None:
    code, out, err = run("verify", str(broken_door(tmp_path)))
    assert code == 1
    assert "property halts_at_door: violated" in out and "never_passes_far: proved" in out
    assert "broken.asp:24:1: error[violated]: property 'halts_at_door' is violated: from GoAlone the policy " \
           "chooses" in err
    assert "  = note: door_open = false" in err and "  = note: door_pos = (" in err and ") m\n" in err
    assert "  = note: robot_vel = (" in err and ") m/s" in err  # every input, with its unit


def test_unknown_exits_4_and_says_why(tmp_path: Path) -> None:
    path = write(tmp_path, CART.replace("gap < stop_gap", "sin(gap / 1 m) > 0.5")
                 + "property calm: from Cruise never to Stop when gap > 0 m && gap < 0.5 m;\n")
    code, out, err = run("verify", str(path))
    assert code == 4 and "property calm: unknown" in out
    assert "warning[unproved]" in err and "sin" in err


def test_programs_with_errors_holes_or_no_properties(tmp_path: Path) -> None:
    code, _, err = run("verify", str(write(tmp_path, CART + "property p: never to Stop when gap < 1 s;\n")))
    assert code == 1 and "error[dim-mismatch]" in err
    code, _, err = run("verify", str(write(tmp_path, CART.replace("gap < stop_gap", "gap < ??"), "h.asp")))
    assert code == 1 and "error[has-holes]" in err
    code, out, _ = run("verify", str(write(tmp_path, CART, "none.asp")))
    assert code == 0 and out.strip().endswith("none.asp: no properties")
    bad = tmp_path / "latin.asp"
    bad.write_bytes(b"domain d;\naction A;\nparam caf\xe9: m = 1 m;\n")
    assert run("verify", str(bad))[0] == 3


def test_counterexamples_are_demonstrations_labelled_with_the_demanded_action(tmp_path: Path) -> None:
    path = write(tmp_path, CART.replace("from Cruise {", "from Stop {\n    to Cruise when gap > 3 m;\n}\n"
                                         "from Cruise {")
                 + "property stops: from Cruise always to Stop when gap < 2.5 m;\n"
                 + "property waits: from Stop never to Cruise when gap > 2.5 m;\n"
                 + "property never_stops: never to Stop when gap > 2.5 m && gap < 3 m;\n")
    out = tmp_path / "cex.jsonl"
    code, _, err = run("verify", str(path), "--counterexamples", str(out))
    assert code == 1 and "counterexample" in err
    demos = read_jsonl(out)
    policy = compile_file(path).policy
    assert policy is not None
    labels = {(demos.domain.actions[p], demos.domain.actions[n], s) for p, n, s in
              zip(demos.prev, demos.next, demos.source, strict=True)}
    # always: the target; never: the next line that holds without the forbidden one, else staying
    assert ("Cruise", "Stop", "verify:stops") in labels and ("Stop", "Stop", "verify:waits") in labels
    # staying in Stop with nothing to leave by demands no particular action: a note, no example
    assert "never_stops" in err and all(s != "verify:never_stops" for s in demos.source)
    for i in range(len(demos)):  # each is a state where the policy breaks the property
        state, prev = demos.state(i), demos.domain.actions[demos.prev[i]]
        assert interp.step(policy, prev, state) != demos.domain.actions[demos.next[i]]


def test_repair_learns_the_property_back_from_the_counterexamples(tmp_path: Path) -> None:
    broken = broken_door(tmp_path)
    cex, repaired = tmp_path / "cex.jsonl", tmp_path / "repaired.asp"
    assert run("verify", str(broken), "--counterexamples", str(cex))[0] == 1
    code, _, err = run("repair", str(broken), str(cex), "-o", str(repaired))
    assert code == 0, err
    text = repaired.read_text(encoding="utf-8")
    assert "property halts_at_door: from GoAlone always to Halt" in text  # repair keeps the claims
    assert "property never_passes_far:" in text
    code, out, err = run("verify", str(repaired))
    assert code == 0, out + err


def _door_demos(n: int, seed: int) -> Examples:
    """Random hallway states labelled by examples/door.asp, each from GoAlone or Halt."""
    policy = compile_file(DOOR).policy
    assert policy is not None
    rng = random.Random(seed)
    states = [{"goal": [8.0, 0.0], "target": [1.0, 0.0], "robot_vel": [rng.uniform(0, 1), 0.0],
               "human_pos": [[rng.uniform(0.5, 6), rng.uniform(-1, 1)], [100.0, 0.0], [100.0, 0.0]],
               "human_vel": [[0.0, 0.0]] * 3, "human_present": [True, False, False],
               "door_open": rng.random() < 0.5, "door_pos": [rng.uniform(0.3, 5), 0.0]} for _ in range(n)]
    prev = [rng.choice(["GoAlone", "Halt"]) for _ in range(n)]
    nxt = [interp.step(policy, p, s) for p, s in zip(prev, states, strict=True)]
    inputs = {spec.name: np.array([s[spec.name] for s in states], dtype=np.bool_ if spec.kind == "bool"
                                  else np.float64) for spec in SOCNAV.inputs}
    index = SOCNAV.actions.index
    return Examples(SOCNAV, inputs, np.array([index(p) for p in prev]), np.array([index(a) for a in nxt]),
                    np.arange(n, dtype=np.int64), np.zeros(n), np.ones(n), ("test",) * n)


@pytest.mark.slow
def test_synth_fills_a_sketch_and_keeps_its_claims(tmp_path: Path) -> None:
    demos = tmp_path / "door.jsonl"
    write_jsonl(demos, _door_demos(300, 3))
    sketch = write(tmp_path, "use socnav;\nfrom GoAlone {\n    to Halt when !door_open && ??;\n}\n"
                   "from Halt {\n    to GoAlone when door_open;\n}\n"
                   "property leaves_halt: from Halt always to GoAlone when door_open;\n"
                   "assume door_pos.x >= 0 m;\n", "sketch.asp")
    out = tmp_path / "filled.asp"
    code, _, err = run("synth", str(sketch), str(demos), "-o", str(out))
    assert code == 0, err
    text = out.read_text(encoding="utf-8")
    assert "??" not in text and "property leaves_halt:" in text and "assume door_pos.x >= 0 m;" in text
    assert run("verify", str(out))[0] == 0


def test_json_document(tmp_path: Path) -> None:
    code, out, _ = run("verify", "--format", "json", str(broken_door(tmp_path)))
    doc = json.loads(out)
    assert code == 1 and doc["command"] == "verify" and doc["exit_code"] == 1
    first, second = doc["properties"]
    assert (first["name"], first["status"], first["line"]) == ("halts_at_door", "violated", 24)
    assert first["counterexample"]["from"] == "GoAlone" and first["counterexample"]["chosen"] != "Halt"
    assert set(first["counterexample"]["state"]) == {s.name for s in SOCNAV.inputs}
    assert second["status"] == "proved" and second["counterexample"] is None and second["reason"] is None
