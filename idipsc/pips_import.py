"""Translate a pips policy folder (one JSON AST per transition) into `.asp` text over the pips names.

pips (the IDIPS paper's C++ tool) stores a policy as files `Start_Next.json`, one predicate per transition,
plus optionally `transitions.txt` giving the order in which they are tried; the first that holds wins,
otherwise the action stays. Its stored policies were evaluated with operators that differ from their
names (tests/data/pips/README.md): `SqDist` is the plain distance, `Norm` the squared norm, `Cross` adds,
and `Gt`/`Lt` require a margin of 1e-6. `semantics="pips"` reproduces that; `semantics="fixed"` gives each
operator its intended meaning. Either way pips computed in float32 and this translation in float64.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from idipsc.diagnostics import InputFileError, error
from idipsc.domain import SOCNAV
from idipsc.parse import KEYWORDS
from idipsc.pips_translate import ObstacleInput, Semantics, Translator, wrap_rule
from idipsc.units import Dim

SEMANTICS: tuple[Semantics, ...] = ("pips", "fixed")

_TYPE_NUM, _TYPE_VEC, _TYPE_BOOL = 2, 3, 5  # pips' `enum Type { NODE, VAR, NUM, VEC, OP, BOOL, STATE }`
_MAX_SPLITS = 200_000  # combinations of file-name splits tried before asking for --actions


def _bad(message: str, *notes: str) -> InputFileError:
    return InputFileError(error("bad-pips", message, None, *notes))


@dataclass(frozen=True)
class PipsRule:
    source: str
    target: str
    file: str
    tree: dict[str, Any] = field(repr=False)


@dataclass(frozen=True)
class PipsPolicy:
    """The predicates of a folder in the order pips tries them, and those its execution never consults."""

    folder: str
    actions: tuple[str, ...]
    rules: tuple[PipsRule, ...]
    unused: tuple[tuple[PipsRule, str], ...]  # (rule, why pips does not consult it)
    order_from: str  # "transitions.txt" or "file names"


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise _bad(f"{path}: cannot read the file: {exc}") from None
    except json.JSONDecodeError as exc:
        raise _bad(f"{path}: not JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except RecursionError:
        raise _bad(f"{path}: not a pips predicate: its JSON is nested thousands deep") from None
    if not isinstance(data, dict) or "node" not in data:
        raise _bad(f"{path}: not a pips predicate (a JSON object with a \"node\" key)")
    problem = _tree_problem(data, "", 0)
    if problem is not None:
        raise _bad(f"{path}: not a pips predicate: {problem}",
                   "pips nodes are {\"node\": \"BinOp\"|\"UnOp\"|\"Feature\"|\"Param\"|\"Var\"|\"Num\"|"
                   "\"Bool\"|\"Vec\", ...} (tests/data/pips/README.md)")
    return data


# What each kind of pips node must hold, checked before translating so that a damaged file is a
# diagnostic, never a crash inside the translator: child nodes, and the values that become .asp text.
_CHILDREN = {"BinOp": ("left", "right"), "UnOp": ("input",)}
_MAX_DEPTH = 200  # far deeper than any pips predicate; the translator recurses once per level
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _finite(x: object) -> bool:
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:  # an integer beyond any float
        return False


def _name_problem(name: object, what: str) -> str | None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        return f"{what} name {name!r} is not a name (letters, digits and _)"
    if name in KEYWORDS:
        return f"{what} name {name!r} is an .asp keyword"
    return None


def _leaf_problem(node: dict[str, Any], kind: str) -> str | None:
    value = node.get("value")
    if kind == "Num" and not _finite(value):
        return f"a Num node's value {value!r} is not a finite number"
    if kind == "Bool" and not isinstance(value, bool):
        return f"a Bool node's value {value!r} is not true or false"
    if kind == "Vec" and not (isinstance(value, list) and len(value) == 2 and all(_finite(x) for x in value)):
        return f"a Vec node's value {value!r} is not two finite numbers"
    if kind == "Var":
        if not isinstance(node.get("type"), int) or isinstance(node.get("type"), bool):
            return f"variable {node.get('name')!r} has type {node.get('type')!r}, not a pips type number"
        dim = node.get("dim")
        if dim is not None and not (isinstance(dim, list) and len(dim) == 3
                                    and all(isinstance(k, int) and not isinstance(k, bool) and abs(k) < 100
                                            for k in dim)):
            return f"variable {node.get('name')!r} has dim {dim!r}, not three small integers [L, T, M]"
        return _name_problem(node.get("name"), "a variable")
    if kind == "Param" and "name" in node:
        return _name_problem(node["name"], "a parameter")
    return None


def _tree_problem(node: object, where: str, depth: int) -> str | None:
    """What makes `node` no pips tree, or None."""
    if depth > _MAX_DEPTH:
        return f"it is nested more than {_MAX_DEPTH} nodes deep"
    if not isinstance(node, dict) or not isinstance(node.get("node"), str):
        return f"{where or 'the top'} is not a node (an object with a \"node\" kind)"
    kind = node["node"]
    if kind in _CHILDREN and not isinstance(node.get("op"), str):
        return f"a {kind} node has no operator (\"op\")"
    # required children, and every other child object (the importer reads all of them)
    children = [(key, node.get(key)) for key in ("left", "right", "input", "value")
                if key in _CHILDREN.get(kind, ()) or isinstance(node.get(key), dict)]
    for key, child in children:
        problem = _tree_problem(child, f"the {key!r} of a {kind} node", depth + 1)
        if problem is not None:
            return problem
    return _leaf_problem(node, kind)


def _splits(stem: str) -> list[tuple[str, str]]:
    parts = stem.split("_")
    return [("_".join(parts[:i]), "_".join(parts[i:])) for i in range(1, len(parts))]


def split_names(stems: Sequence[str], known: Sequence[str] = ()) -> dict[str, tuple[str, str]]:
    """Each `Start_Next` file stem split into its two action names.

    Action names may contain `_` themselves (`GO_ALONE_STOP`), so the split is chosen for the whole folder:
    the one that needs the fewest distinct action names (`GO_ALONE_GO_ALONE` settles `GO_ALONE`). With
    `known` names, only splits into those are allowed. A tie between different splits is an error that
    asks for the names.
    """
    options: list[list[tuple[str, str]]] = []
    for stem in stems:
        ways = [s for s in _splits(stem) if not known or (s[0] in known and s[1] in known)]
        if not ways:
            want = f" into two of {', '.join(known)}" if known else ""
            raise _bad(f"cannot split the file name {stem}.json{want} (pips names files Start_Next.json)")
        options.append(ways)
    if math.prod(len(o) for o in options) > _MAX_SPLITS:
        raise _bad("too many ways to split the file names into action names", "give them with --actions")
    best: list[tuple[tuple[str, str], ...]] = []
    best_size = math.inf
    for combo in itertools.product(*options):
        size = len({a for pair in combo for a in pair})
        if size < best_size:
            best, best_size = [combo], size
        elif size == best_size:
            best.append(combo)
    if len(best) > 1:
        raise _bad("the file names split into action names in more than one way: "
                   + " or ".join(", ".join(f"{s}→{t}" for s, t in combo) for combo in best[:2]),
                   "give the action names with --actions")
    return dict(zip(stems, best[0], strict=True))


def _order_actions(seen: Sequence[str], given: Sequence[str] | None) -> tuple[str, ...]:
    """Given names in their order; else the socnav actions in socnav's order (GoAlone, the initial action,
    first, as pips' social navigation starts), then the others in the order the predicates name them."""
    if given:
        missing = [a for a in seen if a not in given]
        if missing:
            raise _bad(f"the policy uses actions not given with --actions: {', '.join(missing)}")
        return tuple(given)
    ordered = [a for a in SOCNAV.actions if a in seen]
    return tuple(ordered + [a for a in dict.fromkeys(seen) if a not in ordered])


def read_pips_policy(folder: str | Path, actions: Sequence[str] | None = None) -> PipsPolicy:
    """The predicates of a pips policy folder, in the order pips tries them.

    With `transitions.txt` (lines `Start Next`) that file gives the order, as pips' runtime reads it, and a
    predicate file it does not list is never consulted. Without it the order is by file name, and
    self-transition files (`Halt_Halt.json`) are set aside: pips' execution only tries transitions to
    other actions (they are kept in the output as comments).
    """
    root = Path(folder)
    if not root.is_dir():
        raise _bad(f"{root}: not a folder (import-pips reads a folder of pips Start_Next.json files)")
    files = sorted(p for p in root.iterdir() if p.suffix == ".json" and p.is_file())
    order_file = root / "transitions.txt"
    listed: list[tuple[str, str]] | None = None
    if order_file.is_file():
        listed = []
        for number, line in enumerate(order_file.read_text(encoding="utf-8").splitlines(), 1):
            words = line.split()
            if not words:
                continue
            if len(words) != 2:
                raise _bad(f"{order_file}: line {number}: expected `Start Next`, got {line.strip()!r}")
            listed.append((words[0], words[1]))
    if not files and not listed:
        raise _bad(f"{root}: no pips predicate files (Start_Next.json) in the folder")
    known = list(actions or []) or sorted({a for pair in listed or [] for a in pair})
    stems = [p.stem for p in files]
    pairs = split_names(stems, known)
    by_pair = {pairs[p.stem]: p for p in files}
    rules: list[PipsRule] = []
    unused: list[tuple[PipsRule, str]] = []
    if listed is not None:
        for src, tgt in listed:
            path = by_pair.get((src, tgt))
            if path is None:
                raise _bad(f"{order_file} lists {src} {tgt} but {root} has no {src}_{tgt}.json",
                           "pips reads a missing predicate as `false`; remove the line or add the file")
            rules.append(PipsRule(src, tgt, path.name, _read_json(path)))
        for pair, path in by_pair.items():
            if pair not in listed:
                unused.append((PipsRule(*pair, path.name, _read_json(path)), "not listed in transitions.txt"))
    else:
        for (src, tgt), path in sorted(by_pair.items()):
            rule = PipsRule(src, tgt, path.name, _read_json(path))
            if src == tgt:
                unused.append((rule, "a self-transition, which pips' execution does not try"))
            else:
                rules.append(rule)
    seen = [a for r in [*rules, *(u for u, _ in unused)] for a in (r.source, r.target)]
    return PipsPolicy(str(root), _order_actions(seen, actions), tuple(rules), tuple(unused),
                      "transitions.txt" if listed is not None else "file names")


def _vars(node: dict[str, Any], out: dict[str, tuple[str, Dim]], file: str) -> None:
    if node.get("node") == "Var":
        name = str(node.get("name"))
        kinds = {_TYPE_NUM: "num", _TYPE_VEC: "vec", _TYPE_BOOL: "bool"}
        kind = kinds.get(node.get("type", -1))
        if kind is None:
            raise _bad(f"{file}: variable {name!r} has pips type {node.get('type')!r}, not NUM, VEC or BOOL")
        dim = node.get("dim") or [0, 0, 0]
        decl = (kind, Dim.of(L=int(dim[0]), T=int(dim[1]), M=int(dim[2])))
        if out.setdefault(name, decl) != decl:
            raise _bad(f"{file}: variable {name!r} has two types in this policy: {out[name]} and {decl}")
    for key in ("left", "right", "input", "value"):
        child = node.get(key)
        if isinstance(child, dict):
            _vars(child, out, file)


def _comment(text: str, indent: str) -> str:
    """A `//` comment wrapped at 100 columns (pips' trees print long), continuation lines indented."""
    lines = textwrap.wrap(text, 100 - len(indent) - 3, subsequent_indent="    ", break_on_hyphens=False)
    return "\n".join(f"{indent}// {line}" for line in lines)


HEADER = {
    "pips": (
        "// Operator semantics: pips, i.e. as pips' stored policies were evaluated (its interpreter and\n"
        "// library_functions.cpp): SqDist(u, v) is the plain distance |u - v|, Norm(v) the squared norm\n"
        "// v.x^2 + v.y^2, Cross(u, v) is u.x*v.y + u.y*v.x, Gt(a, b) is a - b > 1e-6 and Lt(a, b) is\n"
        "// a - b < -1e-6 (written `a > b + 0.000001 UNIT`; the `>`/`<` of older pips files are read as\n"
        "// Gt/Lt), AngleDist(a, b) = |a - b| wrapped to [0, pi].\n"
        "// Not reproduced exactly: pips computed in float32 (thresholds are its float32 values, sums\n"
        "// of repaired thresholds are added in float32 here); this file computes in float64, so a value\n"
        "// within about 1e-7 (relative) of a threshold may compare the other way.\n"
    ),
    "fixed": (
        "// Operator semantics: fixed, i.e. each pips operator as its name says: SqDist(u, v) is the\n"
        "// squared distance, Norm(v) the Euclidean norm, Cross(u, v) = u.x*v.y - u.y*v.x, Gt/Lt are\n"
        "// strict `>`/`<` without pips' 1e-6 margin, AngleDist(a, b) = |a - b| wrapped to [0, pi].\n"
        "// Thresholds are the float32 values pips stored; they were learned under pips' semantics, so\n"
        "// this policy may score differently from what pips reported.\n"
    ),
}


def to_asp(policy: PipsPolicy, semantics: Semantics = "pips", *, obstacles: ObstacleInput | None = None,
           domain_name: str = "pips") -> str:
    """The `.asp` text of a pips policy: the domain declared inline, one `to` line per predicate."""
    if semantics not in SEMANTICS:
        raise ValueError(f"unknown semantics {semantics!r}")
    variables: dict[str, tuple[str, Dim]] = {}
    for rule in [*policy.rules, *(r for r, _ in policy.unused)]:
        _vars(rule.tree, variables, rule.file)
    tr = Translator(semantics, variables, obstacles)
    lines_by_source: dict[str, list[str]] = {}
    for rule in policy.rules:
        try:
            text = tr.predicate(rule.tree, f"{rule.source}_{rule.target}")
        except ValueError as exc:
            raise _bad(f"{Path(policy.folder) / rule.file}: {exc}") from None
        where = _comment(f"{rule.file}: {tr.pips_text(rule.tree)}", "    ")
        line = wrap_rule(f"to {rule.target} when ", text, "    ")
        lines_by_source.setdefault(rule.source, []).extend([where, line])
    out = [
        f"// Imported by `idipsc import-pips` from {policy.folder}",
        f"// ({len(policy.rules)} predicates, tried in the order of {policy.order_from}: the first that",
        "// holds wins, otherwise the action stays, as pips executes a policy).",
        HEADER[semantics].rstrip("\n"),
        f"domain {domain_name};",
        "",
        f"action {', '.join(policy.actions)};" + ("  // the first is the initial action"),
    ]
    out.extend(tr.input_lines())
    out.extend(tr.param_lines())
    helpers = tr.helper_lines()
    if helpers:
        out.extend(["", *helpers])
    for source in policy.actions:
        if source in lines_by_source:
            out.extend(["", f"from {source} {{", *lines_by_source[source], "}"])
    if policy.unused:
        out.extend(["", "// Predicate files pips' execution does not consult (kept here for reference):"])
        for rule, why in policy.unused:
            out.append(_comment(f"{rule.file} ({why}): {tr.pips_text(rule.tree)}", ""))
    return "\n".join(out) + "\n"


def import_pips(folder: str | Path, semantics: Semantics = "pips", *, actions: Sequence[str] | None = None,
                obstacles: ObstacleInput | None = None) -> str:
    """Read a pips policy folder and return its `.asp` text (see `to_asp`)."""
    return to_asp(read_pips_policy(folder, actions), semantics, obstacles=obstacles)


__all__ = ["SEMANTICS", "PipsPolicy", "PipsRule", "Semantics", "import_pips", "read_pips_policy",
           "split_names", "to_asp"]
