"""Demonstrations read against a policy must be of its domain: exit 3, naming the file, what it has and
what the policy expects, for every command that reads them so (check, repair and --keep, synth).

A file may have more inputs than the policy reads (a recording with extra sensors) and fewer actions; its
domain name, the actions it declares and the inputs the policy reads must match.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner, Result

from idipsc.cli import main
from idipsc.demos.examples import Examples
from idipsc.demos.load import save_demos
from idipsc.demos.pips import pips_text
from idipsc.domain import SOCNAV, Domain, InputSpec
from idipsc.units import LENGTH, TIME

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
SKETCH = "use socnav;\nfrom GoAlone { to Halt when ??; }\n"
EXPECTS = "expects domain 'socnav' with actions GoAlone, Halt, Follow, Pass"
N = 30


def _state(domain: Domain) -> dict[str, np.ndarray]:
    """Columns of N examples on which door.asp stays in GoAlone: nobody near, the door open and far."""
    far = {"goal": (8.0, 0.0), "target": (1.0, 0.0), "robot_vel": (1.0, 0.0), "human_pos": (100.0, 0.0),
           "human_vel": (0.0, 0.0), "human_present": False, "door_open": True, "door_pos": (100.0, 0.0)}
    out: dict[str, np.ndarray] = {}
    for s in domain.inputs:
        value = far.get(s.name, 1.0)
        dtype = np.bool_ if s.kind == "bool" else np.float64
        item = np.asarray(value if s.kind != "num" else np.ravel(value)[0], dtype=dtype)
        out[s.name] = np.broadcast_to(item, (N, *s.shape)).copy()
    return out


def examples(domain: Domain) -> Examples:
    """N examples of `domain` staying in its first action (GoAlone for socnav and its variants)."""
    zeros = np.zeros(N, dtype=np.int64)
    return Examples(domain, _state(domain), zeros, zeros.copy(), zeros.copy(), np.arange(N) * 0.1, np.ones(N),
                    ("test",) * N)


def _with_input(name: str, spec: InputSpec | None) -> Domain:
    """SOCNAV with input `name` replaced by `spec` (or dropped)."""
    inputs = tuple(s for s in (spec if s.name == name else s for s in SOCNAV.inputs) if s is not None)
    return replace(SOCNAV, inputs=inputs)


CART = Domain("cart", ("Cruise", "Stop"), (InputSpec("gap", "num", LENGTH),))
EXTRA_SENSOR = replace(SOCNAV, inputs=(*SOCNAV.inputs, InputSpec("lidar", "num", LENGTH, 4)))


def write(tmp_path: Path, name: str, domain: Domain) -> Path:
    path = tmp_path / name
    save_demos(path, examples(domain))
    return path


def invoke(command: str, demos: Path, tmp_path: Path, policy: Path = DOOR) -> Result:
    out = str(tmp_path / "out.asp")
    sketch = tmp_path / "sketch.asp"
    sketch.write_text(SKETCH, encoding="utf-8")
    small = ["--max-atoms", "1", "--feature-depth", "1"]  # only the reading is tested: keep synthesis tiny
    args = {
        "check": ["check", str(policy), str(demos)],
        "repair": ["repair", str(policy), str(demos), "-o", out],
        "repair --keep": ["repair", str(policy), str(write(tmp_path, "good.jsonl", SOCNAV)), "--keep", str(demos),
                          "-o", out],
        "synth SKETCH": ["synth", str(sketch), str(demos), "-o", out, *small],
        "synth --domain": ["synth", str(demos), "--domain", "socnav", "-o", out, *small],
    }[command]
    return CliRunner().invoke(main, args)


COMMANDS = ["check", "repair", "repair --keep", "synth SKETCH", "synth --domain"]


def _who(command: str, tmp_path: Path) -> str:
    return {"synth SKETCH": str(tmp_path / "sketch.asp"), "synth --domain": "--domain socnav"}.get(command, str(DOOR))


@pytest.mark.parametrize("suffix", [".mcap", ".jsonl"])
@pytest.mark.parametrize("command", COMMANDS)
def test_a_file_of_another_domain_is_exit_3(command: str, suffix: str, tmp_path: Path) -> None:
    demos = write(tmp_path, "cart" + suffix, CART)
    r = invoke(command, demos, tmp_path)
    assert r.exit_code == 3, (r.stdout, r.stderr)
    assert f"{demos}: error[domain-mismatch]: the demonstrations are of domain 'cart' with actions Cruise, Stop; " \
           f"{_who(command, tmp_path)} {EXPECTS}" in r.stderr
    assert "inputs missing from the file: goal (vec[m]), target (vec[m])" in r.stderr
    assert "more inputs than the policy reads (they are ignored)" in r.stderr  # the rule, as a hint
    assert "Traceback" not in r.output and not (tmp_path / "out.asp").exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_a_file_of_the_domain_is_read(command: str, tmp_path: Path) -> None:
    r = invoke(command, write(tmp_path, "socnav.mcap", SOCNAV), tmp_path)
    assert r.exit_code == 0, (r.stdout, r.stderr)
    assert "domain-mismatch" not in r.stderr


@pytest.mark.parametrize(("domain", "says"), [
    (replace(SOCNAV, actions=("GoAlone", "Wait", "Follow", "Pass")), "actions the policy lacks: Wait"),
    (_with_input("goal", InputSpec("goal", "vec", TIME)), "inputs of another type: goal is vec[s] in the file, "
                                                          "vec[m] in the policy"),
    (_with_input("door_open", InputSpec("door_open", "num")), "door_open is num[1] in the file, bool in the policy"),
    (_with_input("human_vel", InputSpec("human_vel", "vec", LENGTH / TIME, 2)),
     "human_vel is vec[m/s] x2 in the file, vec[m/s] x3 in the policy"),
    (_with_input("door_pos", None), "inputs missing from the file: door_pos (vec[m])"),
])
def test_what_differs_is_named(domain: Domain, says: str, tmp_path: Path) -> None:
    demos = write(tmp_path, "variant.jsonl", domain)
    r = invoke("check", demos, tmp_path)
    assert r.exit_code == 3 and says in r.stderr and f"{DOOR} {EXPECTS}" in r.stderr, r.stderr


def test_extra_inputs_and_fewer_actions_are_accepted(tmp_path: Path) -> None:
    """A recording with more sensors than the policy reads, of a domain version with fewer actions."""
    domain = replace(EXTRA_SENSOR, actions=("GoAlone", "Halt"))
    for suffix in (".mcap", ".jsonl"):
        r = invoke("check", write(tmp_path, "rich" + suffix, domain), tmp_path)
        assert r.exit_code == 0, r.stderr
        assert "satisfaction 1.0000" in r.stdout


def test_another_domain_name_alone_is_an_error_that_says_how_to_relabel(tmp_path: Path) -> None:
    demos = write(tmp_path, "hallway.mcap", replace(SOCNAV, name="hallway"))
    r = invoke("check", demos, tmp_path)
    assert r.exit_code == 3 and "the demonstrations are of domain 'hallway'" in r.stderr
    relabel = f"idipsc demos convert {demos} OUT.mcap --domain {DOOR}"
    assert relabel in r.stderr
    out = tmp_path / "socnav.mcap"
    convert = CliRunner().invoke(main, ["demos", "convert", str(demos), str(out), "--domain", str(DOOR)])
    assert convert.exit_code == 0, convert.stderr
    assert invoke("check", out, tmp_path).exit_code == 0


def test_a_file_without_a_header_is_checked_record_by_record(tmp_path: Path) -> None:
    """Hand-written JSON lines declare no domain: each record must have the policy's inputs and actions."""
    good = examples(SOCNAV)
    demos = tmp_path / "hand.jsonl"
    demos.write_text("".join(json.dumps({"prev": "GoAlone", "next": "GoAlone", "t": 0.1 * i, "state": good.state(i)})
                             + "\n" for i in range(N)), encoding="utf-8")
    assert invoke("check", demos, tmp_path).exit_code == 0
    demos.write_text(demos.read_text().replace('"next": "GoAlone"', '"next": "Cruise"', 1), encoding="utf-8")
    r = invoke("check", demos, tmp_path)
    assert r.exit_code == 3 and "unknown action 'Cruise'" in r.stderr


def test_pips_files_name_no_domain_but_their_actions_count(tmp_path: Path) -> None:
    demos = tmp_path / "cart.json"
    demos.write_text(pips_text(examples(replace(SOCNAV, name="pips", actions=("GO_ALONE", "STOP")))),
                     encoding="utf-8")
    r = invoke("check", demos, tmp_path)
    assert r.exit_code == 3, r.stderr
    assert f"the demonstrations (a pips file, which names no domain) have actions GO_ALONE; {DOOR} {EXPECTS}" \
           in r.stderr


def test_demos_info_reads_as_the_domain_given(tmp_path: Path) -> None:
    """`demos info/convert --domain` relabel: inputs and actions matched by name, the name not compared."""
    demos = write(tmp_path, "hallway.jsonl", replace(EXTRA_SENSOR, name="hallway"))
    r = CliRunner().invoke(main, ["demos", "info", "--format", "json", str(demos), "--domain", str(DOOR)])
    assert r.exit_code == 0, r.stderr
    (info,) = json.loads(r.stdout)["files"]
    assert info["domain"] == "socnav" and "lidar" not in {i["name"] for i in info["inputs"]}
