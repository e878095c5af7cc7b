"""`idipsc synth`: from scratch and from a sketch, budgets, exit codes, atomic and deterministic output."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner
from synthgen import label, random_socnav

from idipsc.cli import main
from idipsc.pipeline import compile_file

pytest.importorskip("idipsc.demos.load")
jsonl = pytest.importorskip("idipsc.demos.jsonl")

PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"  # bundled, see its README
TOY = PIPS / "examples" / "toy.json"
NICE = PIPS / "experiments" / "nice_dipr" / "merged.json"

RULES = """use socnav;
from GoAlone { to Halt when !door_open && norm(door_pos) < 1.5 m; }
from Halt { to GoAlone when door_open; }
"""


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stderr if hasattr(result, "stderr") else result.output


@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("demos") / "socnav.jsonl"
    examples, _ = label(RULES, random_socnav(500, seed=21), noise=0.01, seed=22)
    jsonl.write_jsonl(path, examples)
    return path


def test_toy_from_scratch(tmp_path: Path) -> None:
    out = tmp_path / "toy.asp"
    code, err = _run("synth", str(TOY), "-o", str(out))
    assert code == 0, err
    text = out.read_text()
    assert "to STOP when distance_to_human < stop_distance_to_human;" in text
    assert "satisfaction 1.0000" in err and "GO -> STOP" in err
    assert "choices checked: not validated (one episode)" in err  # one file, one episode: nothing to hold out
    assert ("switches within ±3 steps (replayed from each demonstrated switch): 48/48 demonstrated switches "
            "caught, 48/48 predicted switches right") in err
    assert "      switches: fitted 17/17 caught, 0 spurious; held out —" in err
    assert compile_file(out).ok


def test_the_examples_objective_and_the_switch_window(tmp_path: Path) -> None:
    out = tmp_path / "toy.asp"
    code, err = _run("synth", str(TOY), "-o", str(out), "--objective", "examples", "--switch-window", "0")
    assert code == 0, err
    assert "choices checked" not in err and "switches: fitted" not in err  # the library's example objective
    assert "switches within ±0 steps" in err


def test_socnav_jsonl_with_domain(demos: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.asp"
    code, err = _run("synth", str(demos), "--domain", "socnav", "-o", str(out), "--max-atoms", "2")
    assert code == 0, err
    text = out.read_text()
    assert text.startswith("// synthesized by idipsc synth") and "use socnav;" in text
    assert "to Halt when !door_open && " in text
    assert "always stay" in err


@pytest.mark.slow
@pytest.mark.skipif(not NICE.is_file(), reason="pips data not present")
def test_output_is_deterministic_for_any_jobs(tmp_path: Path) -> None:
    outs = []
    for k, jobs in enumerate(("1", "1", "2")):
        out = tmp_path / f"n{k}.asp"
        code, err = _run("synth", str(NICE), "-o", str(out), "--jobs", jobs)
        assert code == 0, err
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] == outs[2]


def test_below_min_score_exits_4_and_writes_nothing(demos: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.asp"
    code, err = _run("synth", str(demos), "--domain", "socnav", "-o", str(out), "--min-score", "1.0",
                     "--max-atoms", "1")
    assert code == 4, err
    assert not out.exists() and "--write-partial" in err
    code, _ = _run("synth", str(demos), "--domain", "socnav", "-o", str(out), "--min-score", "1.0",
                   "--max-atoms", "1", "--write-partial")
    assert code == 4 and compile_file(out).ok


def test_out_of_time_says_so(demos: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.asp"
    code, err = _run("synth", str(demos), "--domain", "socnav", "-o", str(out), "--timeout", "0.001")
    assert code == 0, err
    assert "out of time" in err and not out.exists()
    code, err = _run("synth", str(demos), "--domain", "socnav", "-o", str(out), "--timeout", "0.001",
                     "--write-partial")
    assert code == 0 and compile_file(out).ok


def test_sketch_is_filled(demos: Path, tmp_path: Path) -> None:
    sketch = tmp_path / "s.asp"
    sketch.write_text("use socnav;\n// keep me\nfrom GoAlone {\n    to Halt when !door_open && ??;\n}\n"
                      "from Halt { to GoAlone when ??; }\n")
    out = tmp_path / "filled.asp"
    code, err = _run("synth", str(sketch), str(demos), "-o", str(out))
    assert code == 0, err
    text = out.read_text()
    assert "// keep me" in text and "??" not in text and "to GoAlone when door_open;" in text
    assert compile_file(out).ok


def test_usage_errors(demos: Path, tmp_path: Path) -> None:
    code, err = _run("synth", str(demos), "-o", str(tmp_path / "x.asp"))
    assert code == 2 and "--domain" in err
    bad = tmp_path / "f.toml"
    bad.write_text('ops = ["warp"]\n')
    code, err = _run("synth", str(demos), "--domain", "socnav", "--features", str(bad))
    assert code == 2 and "warp" in err
    code, err = _run("synth", str(demos), "--domain", "nowhere")
    assert code == 2


SKETCH_WITH_PROPERTY = """use socnav;
param stop: m = ??;
property halts_at_a_closed_door: from GoAlone always to Halt when !door_open && norm(door_pos) < 2 m;
from GoAlone { to Halt when !door_open && norm(door_pos) < stop; }
from Halt { to GoAlone when door_open; }
"""


def test_a_filled_sketch_keeps_the_sketchs_properties(demos: Path, tmp_path: Path) -> None:
    """The demonstrations halt within 1.5 m; the property asks for 2 m: the fill learns from its
    counterexamples until it keeps the property, and says so."""
    sketch = tmp_path / "s.asp"
    sketch.write_text(SKETCH_WITH_PROPERTY)
    out = tmp_path / "filled.asp"
    code, err = _run("synth", str(sketch), str(demos), "-o", str(out))
    assert code == 0, err
    assert "the fill violates halts_at_a_closed_door: learned from" in err and "refused" not in err
    verified = CliRunner().invoke(main, ["verify", str(out)])
    assert verified.exit_code == 0 and "proved" in verified.stdout, verified.output
    stop = compile_file(out).policy.param("stop").default
    assert 2.0 <= stop < 2.5


def test_a_sketch_that_cannot_keep_its_property_is_refused(demos: Path, tmp_path: Path) -> None:
    sketch = tmp_path / "s.asp"
    sketch.write_text(SKETCH_WITH_PROPERTY.replace("!door_open && norm(door_pos) < 2 m",
                                                   "door_open && norm(door_pos) < 1 m"))
    out = tmp_path / "filled.asp"
    code, err = _run("synth", str(sketch), str(demos), "-o", str(out))
    assert code == 4, err
    assert "refused: the fill violates halts_at_a_closed_door" in err and not out.exists()


def test_a_fill_that_can_never_hold_under_the_assumptions_is_refused(demos: Path, tmp_path: Path) -> None:
    """The demonstrations break the sketch's assumption (doors nearer than 5 m): the line cut between them
    can never hold in a state the assumption allows, and synth says so instead of writing it."""
    sketch = tmp_path / "s.asp"
    sketch.write_text("use socnav;\nparam stop: m = ??;\nassume norm(door_pos) > 5 m;\n"
                      "from GoAlone { to Halt when !door_open && norm(door_pos) < stop; }\n"
                      "from Halt { to GoAlone when door_open; }\n")
    out = tmp_path / "filled.asp"
    code, err = _run("synth", str(sketch), str(demos), "-o", str(out))
    assert code == 4, err
    assert "refused: line 4 (GoAlone -> Halt) can never hold under the assumptions" in err
    assert not out.exists()
