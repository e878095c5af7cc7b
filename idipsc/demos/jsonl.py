"""Demonstrations as JSON lines: one DEMOS.md message body per line, for hand-written tests and edits."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

from idipsc.demos.examples import Examples
from idipsc.demos.mcap_format import check_writable
from idipsc.demos.schema import FORMAT, SchemaError, demo_schema, domain_from_schema
from idipsc.demos.validate import DEFAULT_DT, collect, conform, input_error
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import Domain, InputKind, InputSpec
from idipsc.fileio import write_atomic

# A file written by idipsc starts with one header line, `{"idips": {"format": ..., "domain": ..., "schema":
# ...}}`, so that it can be read back without a policy; hand-written files may leave it out, and are then
# read with the policy's domain, or (without one) with a domain inferred from the first record: inputs in
# its key order, kinds from the JSON shapes, no units.
HEADER_KEY = "idips"


def jsonl_text(examples: Examples) -> str:
    """The file's text: the header line, then one compact JSON object per example."""
    check_writable(examples)
    d = examples.domain
    header = {HEADER_KEY: {"format": FORMAT, "domain": d.name, "schema": demo_schema(d)}}
    lines = [json.dumps(header, separators=(",", ":"))]
    for i in range(len(examples)):
        body: dict[str, object] = {"episode": int(examples.episode[i]), "t": float(examples.t[i]),
                                   "prev": d.actions[examples.prev[i]], "next": d.actions[examples.next[i]],
                                   "state": examples.state(i)}
        if examples.weight[i] != 1.0:
            body["weight"] = float(examples.weight[i])
        if examples.source[i]:
            body["source"] = examples.source[i]
        if examples.extra and examples.extra[i]:
            body.update({k: v for k, v in examples.extra[i].items() if k not in body})
        lines.append(json.dumps(body, separators=(",", ":"), allow_nan=False))
    return "\n".join(lines) + "\n"


def write_jsonl(path: str | Path, examples: Examples) -> None:
    """Write demonstrations as JSON lines, atomically."""
    write_atomic(path, jsonl_text(examples))


def _kind_of(value: object) -> tuple[InputKind, int | None] | None:
    def scalar(v: object) -> InputKind | None:
        if isinstance(v, bool):
            return "bool"
        if isinstance(v, (int, float)):
            return "num"
        if isinstance(v, list) and len(v) == 2 and all(scalar(x) == "num" for x in v):
            return "vec"
        return None

    k = scalar(value)
    if k is not None:
        return k, None
    if isinstance(value, list) and value:
        kinds = {scalar(v) for v in value}
        if len(kinds) == 1 and None not in kinds:
            return kinds.pop(), len(value)  # type: ignore[return-value]
    return None


def infer_domain(records: list[tuple[int, object]], file: str) -> Domain:
    """A domain for header-less JSON lines read without a policy: from the first record's state."""
    first_no, first = records[0]
    state = first.get("state") if isinstance(first, dict) else None
    if not isinstance(state, dict):
        raise input_error(file, "the first record has no 'state' object", unit="line", number=first_no,
                          hint="each line is one message body of DEMOS.md")
    inputs = []
    for name, value in state.items():
        kind = _kind_of(value)
        if kind is None:
            raise input_error(file, f"cannot tell the kind of input {name} from its value {value!r}",
                              unit="line", number=first_no, hint="give the policy the demonstrations are for")
        inputs.append(InputSpec(name, kind[0], size=kind[1]))
    actions: list[str] = []
    for _no, rec in records:
        if isinstance(rec, dict):
            for key in ("prev", "next"):
                a = rec.get(key)
                if isinstance(a, str) and a not in actions:
                    actions.append(a)
    if not actions:
        raise input_error(file, "no record names an action", hint='records need "prev" and "next"')
    return Domain("jsonl", tuple(actions), tuple(inputs))


def _lines(file: str, text: str) -> Iterator[tuple[int, str]]:
    for no, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            yield no, line


def read_jsonl(path: str | Path, domain: Domain | None = None, *, salvage: bool = False,
               notes: list[Diagnostic] | None = None) -> Examples:
    """Read JSON lines; bad input raises one InputFileError naming the line (see `read_mcap` for salvage)."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise input_error(file, f"cannot read the file as UTF-8 text: {exc}") from None
    records: list[tuple[int, object]] = []
    pending: InputFileError | None = None
    for no, line in _lines(file, text):
        try:
            records.append((no, json.loads(line)))
        except (ValueError, RecursionError) as exc:  # RecursionError: arrays nested thousands deep
            pending = input_error(file, f"the line is not valid JSON: {exc}", unit="line", number=no,
                                  hint="each line is one JSON object (a DEMOS.md message body)")
            break
    file_domain = None
    if records and isinstance(records[0][1], dict) and HEADER_KEY in records[0][1]:
        no, head = records.pop(0)
        info = head[HEADER_KEY] if isinstance(head, dict) else None
        version = info.get("format") if isinstance(info, dict) else None
        if version != FORMAT:
            raise input_error(file, f"unsupported demonstration format {version!r}; this idipsc reads "
                                    f"{FORMAT!r}", unit="line", number=no)
        try:
            assert isinstance(info, dict)
            file_domain = domain_from_schema(json.dumps(info.get("schema")), info.get("domain"))
        except SchemaError as exc:
            raise input_error(file, f"bad header schema: {exc}", unit="line", number=no) from None
    if pending is not None and not records:
        raise pending
    parse_domain = file_domain or domain
    if parse_domain is None:
        if not records:
            raise input_error(file, "the file holds no records",
                              hint="give the policy, or write a header line")
        parse_domain = infer_domain(records, file)
    triples = ((no, rec, k * DEFAULT_DT) for k, (no, rec) in enumerate(records))
    ex = collect(triples, parse_domain, file, "line", salvage=salvage, notes=notes, pending=pending)
    return ex if domain is None else conform(ex, domain, file, "line", salvage=salvage, notes=notes)
