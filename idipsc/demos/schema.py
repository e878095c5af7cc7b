"""The JSON Schema of a demonstration message, generated from a domain, and the domain rebuilt from it."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from fractions import Fraction
from typing import cast

from idipsc.domain import Domain, InputKind, InputSpec
from idipsc.units import BASES, Dim, format_dim

FORMAT = "idips.demo/1"
SCHEMA_NAME = "idips.Demo"
TOPIC = "/idips/demo"
METADATA_NAME = "idips"

_DRAFT = "https://json-schema.org/draft/2020-12/schema"
_KINDS: tuple[InputKind, ...] = ("num", "vec", "bool")
# Message keys with a meaning; any other top-level key is kept as an "extra" and ignored.
KNOWN_KEYS = frozenset({"episode", "t", "prev", "next", "state", "weight", "source"})
# The most numbers one example may hold, over all its inputs. A schema is only a claim: without a bound, one
# declaring `size: 1000000000` makes the reader lay out (and allocate) gigabytes before any message is read.
# Real domains hold tens of values (socnav: 32); pips obstacle lists hold tens.
MAX_VALUES = 1 << 16


def _scalar_schema(spec: InputSpec) -> dict[str, object]:
    if spec.kind == "num":
        return {"type": "number"}
    if spec.kind == "vec":
        return {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    return {"type": "boolean"}


def input_schema(spec: InputSpec) -> dict[str, object]:
    """The JSON shape of one input, with its SI unit (`x-unit`) and what rebuilds the spec (`x-idips`)."""
    inner = _scalar_schema(spec)
    body: dict[str, object] = (
        inner
        if spec.size is None
        else {"type": "array", "items": inner, "minItems": spec.size, "maxItems": spec.size}
    )
    body["x-unit"] = format_dim(spec.dim)
    body["x-idips"] = {
        "kind": spec.kind,
        "size": spec.size,
        "dim": [str(k) for k in spec.dim.exponents()],
    }
    return body


def demo_schema(domain: Domain) -> dict[str, object]:
    """The schema of one `/idips/demo` message body (DEMOS.md), as a JSON-ready dict."""
    names = [s.name for s in domain.inputs]
    return {
        "$schema": _DRAFT,
        "title": SCHEMA_NAME,
        "description": f"One example <prev, state, next> of the {domain.name!r} domain (idipsc DEMOS.md).",
        "x-domain": domain.name,
        "type": "object",
        "required": ["prev", "next", "state"],
        "properties": {
            "episode": {"type": "integer"},
            "t": {"type": "number", "x-unit": "s"},
            "prev": {"$ref": "#/$defs/action"},
            "next": {"$ref": "#/$defs/action"},
            "weight": {"type": "number", "exclusiveMinimum": 0},
            "source": {"type": "string"},
            "state": {
                "type": "object",
                "required": names,
                "properties": {s.name: input_schema(s) for s in domain.inputs},
            },
        },
        "$defs": {"action": {"type": "string", "enum": list(domain.actions)}},
    }


def schema_bytes(domain: Domain) -> bytes:
    """The schema as the bytes stored in the MCAP Schema record (key order kept: it is the input order)."""
    return json.dumps(demo_schema(domain), separators=(",", ":"), ensure_ascii=True).encode("ascii")


class SchemaError(ValueError):
    """A stored schema from which no domain can be rebuilt."""


def _dim(raw: object) -> Dim:
    if not isinstance(raw, list) or len(raw) != len(BASES):
        raise SchemaError(f"x-idips.dim should be a list of {len(BASES)} exponents, got {raw!r}")
    try:
        exps = [Fraction(str(k)) for k in raw]
    except (ValueError, ZeroDivisionError) as exc:
        raise SchemaError(f"bad dimension exponent in {raw!r}") from exc
    return Dim(*exps)


def _spec(name: str, body: object) -> InputSpec:
    if not isinstance(body, Mapping) or not isinstance(body.get("x-idips"), Mapping):
        raise SchemaError(f"input {name!r} has no x-idips description")
    info = cast(Mapping[str, object], body["x-idips"])
    kind = info.get("kind")
    size = info.get("size")
    if kind not in _KINDS:
        raise SchemaError(f"input {name!r} has unknown kind {kind!r}")
    if size is not None and (not isinstance(size, int) or isinstance(size, bool) or size < 1):
        raise SchemaError(f"input {name!r} has bad size {size!r}")
    if size is not None and size > MAX_VALUES:
        raise SchemaError(f"input {name!r} declares {size} values; an example holds at most {MAX_VALUES}")
    return InputSpec(name, kind, _dim(info.get("dim")), size)


def domain_from_schema(data: bytes | str, name: str | None = None) -> Domain:
    """The domain a stored `idips.Demo` schema was generated from (inverse of `demo_schema`)."""
    try:
        raw = json.loads(data)
    except (ValueError, RecursionError) as exc:
        raise SchemaError(f"the schema is not JSON: {exc}") from exc
    if not isinstance(raw, dict):
        raise SchemaError("the schema is not a JSON object")
    try:
        actions = raw["$defs"]["action"]["enum"]
        state = raw["properties"]["state"]["properties"]
    except (KeyError, TypeError) as exc:
        raise SchemaError("the schema lacks $defs.action.enum or properties.state.properties") from exc
    if (
        not isinstance(actions, list)
        or not actions
        or not all(isinstance(a, str) for a in actions)
        or len(set(actions)) != len(actions)
    ):
        raise SchemaError("the schema's action enum should be a non-empty list of distinct names")
    if not isinstance(state, dict):
        raise SchemaError("the schema's state properties are not an object")
    dname = name if name is not None else raw.get("x-domain")
    if not isinstance(dname, str):
        raise SchemaError("the schema names no domain")
    inputs = tuple(_spec(k, v) for k, v in state.items())
    total = sum(math.prod(s.shape) for s in inputs)
    if total > MAX_VALUES:
        raise SchemaError(f"the inputs declare {total} values per example; an example holds at most {MAX_VALUES}")
    return Domain(dname, tuple(actions), inputs)


def describe_spec(spec: InputSpec) -> str:
    """How an input reads in messages: `vec[m/s] x3`, for diagnostics that compare domains."""
    unit = format_dim(spec.dim)
    text = f"{spec.kind}[{unit}]" if spec.kind != "bool" else "bool"
    return text if spec.size is None else f"{text} x{spec.size}"
