"""`idipsc sim` and `idipsc record` from the command line, and the pictures they draw."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner
from PIL import Image

from idipsc.cli import main
from idipsc.demos.mcap_format import read_mcap
from idipsc.domain import SOCNAV


def invoke(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


def test_sim_prints_a_line_per_trial_and_a_summary() -> None:
    code, out, _ = invoke("sim", "goalone", "--trials", "3", "--humans", "0")
    assert code == 0
    lines = out.strip().splitlines()
    assert len(lines) == 4 and all(line.startswith("trial") for line in lines[:3])
    assert lines[3].startswith("summary: 3 trials  success 100.0%  collisions 0")
    for word in ("time to goal", "force", "blame", "min distance"):
        assert word in lines[3]


def test_sim_json_output() -> None:
    code, out, _ = invoke("sim", "greedy", "--trials", "2", "--humans", "5", "--format", "json",
                          "--time-limit", "10")
    assert code == 0
    doc = json.loads(out)  # one document (docs/JSON.md)
    assert [r["trial"] for r in doc["trials"]] == [0, 1] and doc["trials"][0]["humans"] == 5
    assert doc["summary"]["trials"] == 2


def test_sim_runs_an_asp_policy_through_the_emitted_python(tmp_path: Path) -> None:
    policy = tmp_path / "stop.asp"
    policy.write_text("use socnav;\nfrom GoAlone { to Halt when norm(goal) < 20 m; }\n", encoding="utf-8")
    code, out, _ = invoke("sim", str(policy), "--humans", "0", "--time-limit", "20")
    assert code == 0, out
    # It halts some 8 m into the hallway: the goal is never reached.
    assert "late" in out.splitlines()[0] and "success 0.0%" in out


def test_sim_runs_a_python_callable() -> None:
    code, out, _ = invoke("sim", "idipsc.sim.runner:go_alone", "--humans", "0")
    assert code == 0 and "success 100.0%" in out


def test_sim_bad_policy_is_a_usage_error() -> None:
    code, _, err = invoke("sim", "no_such_module_xyz:f")
    assert code == 2 and "no_such_module_xyz" in err
    code, _, err = invoke("sim", "polite")
    assert code == 2 and "neither" in err


def test_sim_record_and_render(tmp_path: Path) -> None:
    demos, gif, png = tmp_path / "run.mcap", tmp_path / "run.gif", tmp_path / "run.png"
    code, _, _ = invoke("sim", "nice", "--humans", "5", "--time-limit", "8", "--record", str(demos),
                        "--render", str(gif))
    assert code == 0
    ex = read_mcap(demos, SOCNAV)
    assert len(ex) == 80 and set(ex.source) == {"policy:nice"}
    with Image.open(gif) as im:
        assert im.format == "GIF" and getattr(im, "n_frames", 1) == 80
    code, _, _ = invoke("sim", "greedy", "--scenario", "door", "--humans", "1", "--render", str(png))
    assert code == 0
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > im.size[1] > 50


def test_record_writes_demonstrations(tmp_path: Path) -> None:
    out = tmp_path / "door.mcap"
    code, text, _ = invoke("record", "--oracle", "door", "--episodes", "2", "--seed", "3", "-o", str(out),
                           "--humans", "1")
    assert code == 0 and "recorded" in text
    ex = read_mcap(out, SOCNAV)
    assert set(ex.episode.tolist()) == {0, 1} and set(ex.source) == {"oracle:door"}
    assert bool((~ex.inputs["door_open"]).any())  # the door scenario is the default for the door oracle
    jl = tmp_path / "greedy.jsonl"
    code, _, _ = invoke("record", "--oracle", "greedy", "--episodes", "1", "-o", str(jl), "--humans", "5")
    assert code == 0 and len(jl.read_text(encoding="utf-8").splitlines()) > 100


def test_record_corrections_of_a_policy(tmp_path: Path) -> None:
    out = tmp_path / "fix.mcap"
    code, text, _ = invoke("record", "--oracle", "door", "--episodes", "1", "--humans", "0", "--correct",
                           "goalone", "-o", str(out))
    assert code == 0 and "recorded" in text
    ex = read_mcap(out, SOCNAV)
    halt = SOCNAV.actions.index("Halt")
    assert int(((ex.prev == halt) & (ex.next == halt)).sum()) > 10  # the vetoed drives into the closed door
    code, _, err = invoke("record", "--oracle", "door", "--correct", str(tmp_path / "missing.asp"), "-o",
                          str(tmp_path / "y.mcap"))
    assert code == 2 and "missing.asp" in err and not (tmp_path / "y.mcap").exists()


def test_record_refuses_an_unknown_output_kind(tmp_path: Path) -> None:
    code, _, err = invoke("record", "--oracle", "nice", "-o", str(tmp_path / "x.txt"))
    assert code == 2 and ".mcap" in err
    assert not (tmp_path / "x.txt").exists()


def answers_nonsense(prev: str, state: object) -> str:
    return "Dance"


def test_a_policy_answering_a_non_action_is_an_error_not_a_crash() -> None:
    code, _, err = invoke("sim", f"{__name__}:answers_nonsense", "--humans", "0")
    assert code == 1 and "'Dance'" in err
