"""One entry point for every demonstration format, chosen by the file's extension (DEMOS.md)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from idipsc.demos.examples import Examples, concat
from idipsc.demos.jsonl import HEADER_KEY, read_jsonl, write_jsonl
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.demos.mcap_scan import Scan, iter_scan
from idipsc.demos.pips import pips_domain, read_pips, write_pips
from idipsc.demos.ros2 import read_ros2
from idipsc.demos.schema import (
    FORMAT,
    METADATA_NAME,
    SCHEMA_NAME,
    TOPIC,
    SchemaError,
    describe_spec,
    domain_from_schema,
)
from idipsc.demos.validate import conform, input_error
from idipsc.demos.window import window as window_examples
from idipsc.diagnostics import Diagnostic, IdipscError
from idipsc.domain import Domain, InputSpec

DEMO_EXTENSIONS = (".mcap", ".jsonl", ".json")

# Read against a policy (`expected_by`), a file must share with it: its domain name (where the file names
# one), every action it declares, and every input the policy reads, of the same kind, size and unit. It may
# declare fewer actions, and more inputs: a recording with extra sensors serves every policy of its domain
# (the extra inputs are dropped on reading).
DOMAIN_RULE = ("a file may have more inputs than the policy reads (they are ignored) and fewer actions, but "
               "its domain name, every action it declares and every input the policy reads must match")


def is_demo_file(path: str | Path) -> bool:
    return Path(path).suffix.lower() in DEMO_EXTENSIONS


@dataclass(frozen=True)
class Declared:
    """What a file says it was recorded for. pips files name no domain, and their variables are mapped onto
    the policy's inputs (`--varmap`), so only their actions are theirs to compare."""

    name: str | None
    actions: tuple[str, ...]
    inputs: tuple[InputSpec, ...] | None


def _of_domain(d: Domain) -> Declared:
    return Declared(d.name, d.actions, d.inputs)


def _mcap_declared(path: Path) -> Declared | None:
    """The domain in an idips MCAP file's metadata and schema, from the records before its first messages."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    sc = Scan()
    for _segment in iter_scan(data, lambda ch: ch.topic == TOPIC, sc):
        if METADATA_NAME in sc.metadata:
            break  # a channel's schema comes before its messages: the header is complete
    meta = sc.metadata.get(METADATA_NAME, {})
    channel = next((c for c in sc.channels.values() if c.topic == TOPIC), None)
    schema = sc.schemas.get(channel.schema_id) if channel is not None else None
    if meta.get("format") != FORMAT or schema is None or schema.name != SCHEMA_NAME:
        return None
    try:
        return _of_domain(domain_from_schema(schema.data, meta.get("domain")))
    except SchemaError:
        return None


def _jsonl_declared(path: Path) -> Declared | None:
    """The domain in a JSON-lines file's header line (files written by hand may have none)."""
    try:
        with path.open(encoding="utf-8-sig") as f:  # as the reader, it takes a byte-order mark
            first = next((line for line in f if line.strip()), None)
        head = json.loads(first) if first is not None else None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    info = head.get(HEADER_KEY) if isinstance(head, dict) else None
    if not isinstance(info, dict) or info.get("format") != FORMAT:
        return None
    try:
        return _of_domain(domain_from_schema(json.dumps(info.get("schema")), info.get("domain")))
    except SchemaError:
        return None


def _pips_declared(path: Path) -> Declared | None:
    try:
        return Declared(None, pips_domain(path).domain.actions, None)
    except IdipscError:
        return None


def declared_domain(path: str | Path) -> Declared | None:
    """What a demonstration file declares of its domain; None where it declares nothing (JSON lines without
    a header) or cannot be read (then reading it says what is wrong)."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".mcap":
        return _mcap_declared(p)
    if ext == ".jsonl":
        return _jsonl_declared(p)
    return _pips_declared(p) if ext == ".json" else None


def _who(expected_by: str) -> str:
    return expected_by if expected_by.endswith(".asp") else f"--domain {expected_by}"


def _input_problems(have: Sequence[InputSpec], want: Domain) -> list[str]:
    by_name = {s.name: s for s in have}
    missing = [f"{s.name} ({describe_spec(s)})" for s in want.inputs if s.name not in by_name]
    retyped = [f"{s.name} is {describe_spec(by_name[s.name])} in the file, {describe_spec(s)} in the policy"
               for s in want.inputs
               if s.name in by_name and (by_name[s.name].kind, by_name[s.name].size, by_name[s.name].dim)
               != (s.kind, s.size, s.dim)]
    out = [f"inputs missing from the file: {', '.join(missing)}"] if missing else []
    return out + ([f"inputs of another type: {'; '.join(retyped)}"] if retyped else [])


def domain_problems(have: Declared, want: Domain) -> list[str]:
    """Why a file declaring `have` is not of domain `want` (empty when it is); see DOMAIN_RULE."""
    out = [] if have.name is None or have.name == want.name else [f"the domain is {have.name!r}"]
    foreign = [a for a in have.actions if a not in want.actions]
    if foreign:
        out.append(f"actions the policy lacks: {', '.join(foreign)}")
    return out + (_input_problems(have.inputs, want) if have.inputs is not None else [])


def check_domain(path: str | Path, want: Domain, expected_by: str) -> None:
    """InputFileError (exit 3) naming the file, its domain and the policy's, when they differ."""
    have = declared_domain(path)
    if have is None:
        return  # records are checked one by one against `want` as they are read
    problems = domain_problems(have, want)
    if not problems:
        return
    who = _who(expected_by)
    actions = ", ".join(have.actions)
    what = (f"the demonstrations are of domain {have.name!r} with actions {actions}" if have.name is not None
            else f"the demonstrations (a pips file, which names no domain) have actions {actions}")
    message = f"{what}; {who} expects domain {want.name!r} with actions {', '.join(want.actions)}"
    details = [p for p in problems if not p.startswith("the domain is ")]
    hint = DOMAIN_RULE
    if not details:  # only the name differs: the examples would fit
        hint += (f"; if they are of this domain under another name, relabel them: idipsc demos convert {path} "
                 f"OUT{Path(path).suffix} --domain {expected_by}")
    raise input_error(str(path), "; ".join([message, *details]), code="domain-mismatch", hint=hint)


def load_demos(path: str | Path, domain: Domain | None, *, salvage: bool = False,
               varmap: Mapping[str, str] | None = None, window: int | None = None,
               mapping: Path | None = None, notes: list[Diagnostic] | None = None,
               expected_by: str | None = None) -> Examples:
    """Read one demonstration file: `.mcap` (idips demonstrations, or with `mapping` a ROS 2 bag),
    `.jsonl`, or `.json` (pips, mapped with `varmap`). With `domain`, the examples are checked against
    it and returned over it. `window` keeps only the examples near action changes (see window.py).
    Warnings (what `salvage` kept, defaults filled in) are appended to `notes`.

    `expected_by` (a policy file, or a domain's name) makes it strict: a file declaring another domain than
    `domain` is an error before any example is read (`check_domain`); without it, inputs and actions are
    only matched by name, as `demos convert --domain` relabels files.
    """
    file = str(path)
    ext = Path(path).suffix.lower()
    if ext not in DEMO_EXTENSIONS:
        raise input_error(file, f"unknown demonstration format {ext or '(no extension)'!r}",
                          hint="demonstrations are .mcap, .jsonl or pips .json files")
    if varmap is not None and ext != ".json":
        raise input_error(file, "a variable map (--varmap) applies to pips .json files only")
    if mapping is not None and ext != ".mcap":
        raise input_error(file, "a ROS 2 mapping (--mapping) applies to .mcap bags only",
                          hint='see "ROS 2 bags" in docs/DEMOS.md')
    if domain is not None and expected_by is not None and mapping is None:  # a ROS 2 mapping makes its domain
        check_domain(path, domain, expected_by)
    if ext == ".mcap":
        ex = (read_ros2(path, mapping, domain, salvage=salvage, notes=notes) if mapping is not None
              else read_mcap(path, domain, salvage=salvage, notes=notes))
    elif ext == ".jsonl":
        ex = read_jsonl(path, domain, salvage=salvage, notes=notes)
    else:
        ex = read_pips(path, varmap, domain, notes=notes)
        if domain is not None:
            ex = conform(ex, domain, file, "timestep")
    return ex if window is None else window_examples(ex, window)


def load_many(paths: Sequence[str | Path], domain: Domain | None, *, salvage: bool = False,
              varmap: Mapping[str, str] | None = None, window: int | None = None,
              mapping: Path | None = None, notes: list[Diagnostic] | None = None,
              expected_by: str | None = None) -> Examples:
    """Several files as one set of examples (episodes kept apart). Without `domain`, the first file's
    domain is used for the rest, so that e.g. del_1.json … del_4.json load together. `expected_by`: as for
    `load_demos`."""
    if not paths:
        raise ValueError("load_many needs at least one file")
    parts: list[Examples] = []
    want = domain
    for p in paths:
        ex = load_demos(p, want, salvage=salvage, varmap=varmap, mapping=mapping, notes=notes,
                        expected_by=expected_by if domain is not None else None)
        want = want or ex.domain
        parts.append(ex)
    ex = concat(parts) if len(parts) > 1 else parts[0]
    return ex if window is None else window_examples(ex, window)


def save_demos(path: str | Path, examples: Examples, *, compression: str = "zstd") -> None:
    """Write examples in the format the extension names (atomically): .mcap, .jsonl or pips .json."""
    ext = Path(path).suffix.lower()
    if ext == ".mcap":
        write_mcap(path, examples, compression=compression)
    elif ext == ".jsonl":
        write_jsonl(path, examples)
    elif ext == ".json":
        write_pips(path, examples)
    else:
        raise ValueError(f"unknown demonstration format {ext!r}: use .mcap, .jsonl or .json")
