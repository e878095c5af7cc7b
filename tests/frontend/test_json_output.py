"""Every command with `--format json` prints one JSON document on stdout, with the keys docs/JSON.md lists.

The commands are found in the click command tree, so that a new `--format json` command fails here until
it has cases below and a section in docs/JSON.md. Each document is checked against the tables of its
section both ways: every key it has is documented (with its type), every documented key is there.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click
import numpy as np
import pytest
from click.testing import CliRunner

from idipsc.cli import main
from idipsc.demos.examples import Examples
from idipsc.demos.load import save_demos
from idipsc.domain import SOCNAV, Domain, InputSpec
from idipsc.units import LENGTH

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "JSON.md"
DOOR = ROOT / "examples" / "door.asp"
ENVELOPE = ""  # the section "Every document"

_SECTION = re.compile(r"^## (?:`idipsc (?P<command>[a-z -]+)`|Every document)\s*$")
_ROW = re.compile(r"^\| `(?P<key>[^`]+)` \| (?P<type>[^|]*) \|")
_OPTIONAL = "only with"


# ---- what docs/JSON.md promises ---------------------------------------------------------------------

@dataclass(frozen=True)
class Key:
    type: str  # the table's type cell, e.g. "int or null"
    optional: bool  # present only with some option (the meaning says "only with ...")


def documented() -> dict[str, dict[str, Key]]:
    """Section ("" for every document, else the command) -> key path -> what the table says of it."""
    out: dict[str, dict[str, Key]] = {}
    section: str | None = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        head = _SECTION.match(line)
        if head:
            section = head.group("command") or ENVELOPE
            out[section] = {}
            continue
        row = _ROW.match(line)
        if row and section is not None:
            out[section][row.group("key")] = Key(row.group("type").strip(), _OPTIONAL in line)
    return out


def examples_in_doc() -> list[tuple[str, str]]:
    """(section, JSON text) of every ```json block of docs/JSON.md."""
    out: list[tuple[str, str]] = []
    section = ENVELOPE
    block: list[str] | None = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        head = _SECTION.match(line)
        if head:
            section = head.group("command") or ENVELOPE
        elif line.strip() == "```json":
            block = []
        elif line.strip() == "```" and block is not None:
            out.append((section, "\n".join(block)))
            block = None
        elif block is not None:
            block.append(line)
    return out


def _type_ok(value: object, spec: str) -> bool:
    if value is None:
        return "null" in spec
    kind = spec.split(" or ")[0].strip()
    if kind == "list of strings":
        return isinstance(value, list) and all(isinstance(v, str) for v in value)
    checks: dict[str, Callable[[object], bool]] = {
        "string": lambda v: isinstance(v, str),
        "bool": lambda v: isinstance(v, bool),
        "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "float": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
        "list": lambda v: isinstance(v, list),
        "object": lambda v: isinstance(v, dict),
        "map": lambda v: isinstance(v, dict),  # an object keyed by names (inputs), not documented one by one
    }
    return kind in checks and checks[kind](value)


def _parent(path: str) -> str:
    return path.rsplit(".", 1)[0] if "." in path else ""


def problems(value: object, schema: dict[str, Key], path: str = "") -> list[str]:
    """Where `value` (the document, or a part of it at `path`) differs from the documented keys."""
    if path.endswith("diagnostics[]"):
        path = "diagnostics[]"  # a policy's own diagnostics are the objects of the top-level list
    if isinstance(value, list):
        return [p for item in value for p in problems(item, schema, path + "[]")]
    if not isinstance(value, dict):
        return []
    out: list[str] = []
    children = {k: v for k, v in schema.items() if _parent(k) == path}
    for name, item in value.items():
        key = f"{path}.{name}" if path else name
        if key not in children:
            out.append(f"`{key}` is not in docs/JSON.md")
        elif not _type_ok(item, children[key].type):
            out.append(f"`{key}` is {item!r}, not {children[key].type}")
        if key in children and children[key].type.startswith("map"):
            continue
        out.extend(problems(item, schema, key))
    given = {f"{path}.{name}" if path else name for name in value}
    out.extend(f"`{k}` is missing" for k, spec in children.items() if not spec.optional and k not in given)
    return out


def schema_of(command: str) -> dict[str, Key]:
    docs = documented()
    assert command in docs, f"docs/JSON.md has no section ## `idipsc {command}`"
    return {**docs[ENVELOPE], **docs[command]}


# ---- the commands ----------------------------------------------------------------------------------

def _takes_json(cmd: click.Command) -> bool:
    return any(isinstance(p, click.Option) and "--format" in p.opts and isinstance(p.type, click.Choice)
               and "json" in p.type.choices for p in cmd.params)


def json_commands() -> list[str]:
    """Every command of the tree (`check`, `demos info`, ...) that has `--format json`."""
    ctx = click.Context(main)
    found: list[str] = []

    def walk(group: click.Group, prefix: list[str]) -> None:
        for name in group.list_commands(ctx):
            cmd = group.get_command(ctx, name)
            if isinstance(cmd, click.Group):
                walk(cmd, [*prefix, name])
            elif cmd is not None and _takes_json(cmd):
                found.append(" ".join([*prefix, name]))

    walk(main, [])
    return found


@dataclass(frozen=True)
class Files:
    clean: Path  # a socnav policy that checks
    bad: Path  # one with a dimension error
    demos: Path  # socnav demonstrations
    other: Path  # demonstrations of another domain
    claims: Path | None = None  # a cart policy with a proved and a violated property
    unproved: Path | None = None  # one whose property the verifier can neither prove nor refute


@dataclass(frozen=True)
class Case:
    label: str
    args: list[str]
    code: int
    check: Callable[[dict[str, Any]], None] = lambda doc: None


def _scored(doc: dict[str, Any]) -> None:
    (entry,) = doc["files"]
    assert entry["demos"]["examples"] == 40 and entry["demos"]["files"]


def _has_error(code: str) -> Callable[[dict[str, Any]], None]:
    def check(doc: dict[str, Any]) -> None:
        assert any(d["code"] == code and d["severity"] == "error" for d in doc["diagnostics"]), doc
    return check


def _statuses(*expected: str) -> Callable[[dict[str, Any]], None]:
    def check(doc: dict[str, Any]) -> None:
        assert [p["status"] for p in doc["properties"]] == list(expected), doc
    return check


def _sim_ran(doc: dict[str, Any]) -> None:
    assert len(doc["trials"]) == 1 and doc["summary"]["trials"] == 1


SIM = ["--humans", "0", "--time-limit", "0.5"]  # a few steps: the simulator is not what is tested here

CASES: dict[str, Callable[[Files], list[Case]]] = {
    "check": lambda f: [
        Case("clean", [str(f.clean)], 0),
        Case("errors", [str(f.bad)], 1, _has_error("dim-mismatch")),
        Case("demos", [str(f.clean), str(f.demos)], 0, _scored),
        Case("below --fail-under", [str(f.clean), str(f.demos), "--fail-under", "1"], 4),
        Case("demos of another domain", [str(f.clean), str(f.other)], 3, _has_error("domain-mismatch")),
    ],
    "demos info": lambda f: [
        Case("demos", [str(f.demos)], 0, lambda doc: None),
        Case("clean --domain", [str(f.demos), "--domain", str(f.clean)], 0),
        Case("errors in --domain", [str(f.demos), "--domain", str(f.bad)], 1, _has_error("dim-mismatch")),
        Case("unreadable", [str(f.bad.with_suffix(".jsonl"))], 3, _has_error("bad-demos")),
    ],
    "sim": lambda f: [
        Case("clean", [str(f.clean), *SIM], 0, _sim_ran),
        Case("errors", [str(f.bad), *SIM], 1, _has_error("dim-mismatch")),
    ],
    "verify": lambda f: [
        Case("proved", [str(f.clean)], 0, _statuses("proved", "proved")),
        Case("violated", [str(f.claims)], 1, _statuses("proved", "violated")),
        Case("unknown", [str(f.unproved)], 4, _statuses("unknown")),
        Case("errors", [str(f.bad)], 1, _has_error("dim-mismatch")),
    ],
}


def _examples(domain: Domain, n: int) -> Examples:
    """n examples over `domain`, all inputs zero (false), the actions in runs of ten."""
    inputs: dict[str, Any] = {s.name: np.zeros((n, *s.shape), dtype=np.bool_ if s.kind == "bool" else np.float64)
                              for s in domain.inputs}
    nxt = (np.arange(n) // 10 % len(domain.actions)).astype(np.int64)
    prev = np.r_[nxt[:1], nxt[:-1]]
    return Examples(domain, inputs, prev, nxt, np.zeros(n, dtype=np.int64), np.arange(n) * 0.1, np.ones(n),
                    ("test",) * n)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    d = tmp_path_factory.mktemp("json")
    bad = d / "bad.asp"
    bad.write_text("use socnav;\nfrom GoAlone { to Halt when norm(goal) < 2 s; }\n", encoding="utf-8")
    (d / "bad.jsonl").write_text("not json\n", encoding="utf-8")
    demos, other = d / "demos.jsonl", d / "cart.jsonl"
    save_demos(demos, _examples(SOCNAV, 40))
    save_demos(other, _examples(Domain("cart", ("Cruise", "Stop"), (InputSpec("gap", "num", LENGTH),)), 20))
    claims, unproved = d / "claims.asp", d / "unproved.asp"
    cart = "domain cart;\naction Cruise, Stop;\ninput gap: num[m];\n"
    claims.write_text(cart + "from Cruise { to Stop when gap < 2 m; }\n"
                      "property stops: from Cruise always to Stop when gap < 1 m;\n"
                      "property cruises: from Cruise never to Stop when gap > 1.5 m;\n", encoding="utf-8")
    unproved.write_text(cart + "from Cruise { to Stop when sin(gap / 1 m) > 0.5; }\n"  # sin is only bounded
                        "property calm: from Cruise never to Stop when gap > 0 m && gap < 0.5 m;\n", encoding="utf-8")
    return Files(DOOR, bad, demos, other, claims, unproved)


def test_every_json_command_has_cases_and_docs() -> None:
    commands = json_commands()
    assert {"check", "demos info", "sim"} <= set(commands)
    missing = set(commands) - set(CASES)
    assert not missing, f"add cases here, and a section to docs/JSON.md, for: {', '.join(sorted(missing))}"
    assert set(documented()) == {ENVELOPE, *commands}


@pytest.mark.parametrize("command", json_commands())
def test_stdout_is_one_documented_document(command: str, files: Files) -> None:
    schema = schema_of(command)
    for case in CASES[command](files):
        result = CliRunner().invoke(main, [*command.split(), "--format", "json", *case.args])
        what = f"idipsc {command} ({case.label})"
        assert result.exit_code == case.code, (what, result.stdout, result.stderr)
        doc = json.loads(result.stdout)  # the whole of stdout
        assert result.stdout.count("\n") == 1, what
        assert (doc["command"], doc["exit_code"], doc["ok"]) == (command, case.code, case.code == 0), what
        assert problems(doc, schema) == [], what
        # stderr: the same diagnostics as JSON lines (and plain-text notes), never the document
        lines = [json.loads(line) for line in result.stderr.splitlines() if line.startswith("{")]
        assert lines == doc["diagnostics"], what
        case.check(doc)


@pytest.mark.parametrize(("section", "text"), examples_in_doc())
def test_the_examples_in_the_docs_are_documents(section: str, text: str) -> None:
    assert problems(json.loads(text), schema_of(section)) == []


def test_a_usage_error_prints_no_document(files: Files) -> None:
    result = CliRunner().invoke(main, ["check", "--format", "json", str(ROOT / "README.md")])
    assert result.exit_code == 2 and result.stdout == ""


def test_dump_after_is_documented() -> None:
    result = CliRunner().invoke(main, ["check", "--format", "json", "--dump-after", "resolve", str(DOOR)])
    assert result.exit_code == 0
    doc = json.loads(result.stdout)
    assert problems(doc, schema_of("check")) == [] and doc["files"][0]["dump"].startswith("modules ")
