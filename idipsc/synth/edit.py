"""Text-level edits of a policy file: splice at source spans so every untouched byte stays as it was."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from idipsc import ast, ir
from idipsc.pipeline import Compilation
from idipsc.printer import wrap_condition


class EditError(ValueError):
    """An edit that cannot be made in the file's text (a rule from a `use`d file, a hole as default)."""


@dataclass(frozen=True, slots=True)
class Edit:
    """Replace `text[start:end]` by `new`; `start == end` inserts. Positions are str offsets."""

    start: int
    end: int
    new: str
    order: int = 0  # among insertions at one position, lower first


def module_of(comp: Compilation) -> ast.Module:
    """The parsed file a compilation came from (its surface AST)."""
    root = comp.resolved.root
    if root is None:
        raise EditError("the file did not parse")
    return root


def _line_end(text: str, pos: int) -> int:
    """The offset just past the newline that ends the line containing `pos` (or the end of text)."""
    i = text.find("\n", pos)
    return len(text) if i < 0 else i + 1


def _line_start(text: str, pos: int) -> int:
    return text.rfind("\n", 0, pos) + 1


def replace_predicate(rule: ir.Rule, new_pred: str, path: str) -> Edit:
    """Splice a rule's predicate text; the rest of the `to` line and the file stays byte-identical."""
    span = rule.pred_span
    if span.file != path:
        raise EditError(f"the rule on {span.file}:{span.line} is not in {path}")
    return Edit(span.start_pos, span.end_pos, new_pred)


def param_default(comp: Compilation, name: str, number: str) -> Edit:
    """Change a param's default to `number` (in the literal's own unit), keeping the unit as written.

    A comment after the declaration keeps its column where the spaces before it allow.
    """
    for d in module_of(comp).decls:
        if isinstance(d, ast.ParamDecl) and d.name.name == name:
            match d.default:
                case ast.Num(text=text, span=span):
                    start, end = span.start_pos, span.start_pos + len(text)
                case ast.UnOp(op="-", operand=ast.Num(text=text, span=inner), span=span):
                    start, end = span.start_pos, inner.start_pos + len(text)
                case _:
                    raise EditError(f"param {name!r} has no numeric default to change")
            src = comp.sources.get(d.span.file, "")
            stop = d.span.end_pos
            k = stop
            while k < len(src) and src[k] in " \t":
                k += 1
            if k > stop and src[k : k + 2] in ("//", "/*") and "\t" not in src[stop:k]:
                pad = max(1, (k - stop) - (len(number) - (end - start)))
                return Edit(start, k, number + src[end:stop] + " " * pad)
            return Edit(start, end, number)
    raise EditError(f"param {name!r} is not declared in {comp.path}")


def rule_predicate(comp: Compilation, rule: ir.Rule) -> ast.Expr:
    """The surface AST of a rule's predicate as written (its `fn` calls not inlined, its parentheses kept)."""
    for d in module_of(comp).decls:
        if isinstance(d, ast.FromBlock):
            for r in d.rules:
                if r.pred.span.file == rule.pred_span.file and r.pred.span.start_pos == rule.pred_span.start_pos:
                    return r.pred
    raise EditError(f"no predicate at {rule.pred_span.file}:{rule.pred_span.line}")


def drop_params(comp: Compilation, text: str, names: Iterable[str]) -> list[Edit]:
    """Remove the declaration lines of these params of the file (their whole lines, one param each)."""
    wanted = set(names)
    return [Edit(_line_start(text, d.span.start_pos), _line_end(text, d.span.end_pos), "")
            for d in module_of(comp).decls
            if isinstance(d, ast.ParamDecl) and d.name.name in wanted and d.span.file == comp.path]


def literal_unit(comp: Compilation, name: str) -> str | None:
    """The unit a param's default literal is written in (`cm` in `= 30 cm`), None for a bare number."""
    for d in module_of(comp).decls:
        if isinstance(d, ast.ParamDecl) and d.name.name == name:
            lit = d.default.operand if isinstance(d.default, ast.UnOp) else d.default
            return lit.unit if isinstance(lit, ast.Num) else None
    return None


def new_params(comp: Compilation, text: str, lines: Sequence[str]) -> Edit:
    """Insert `param` lines after the file's last param (else after its last input, action, domain or
    `use` declaration, else at the top)."""
    decls = module_of(comp).decls
    anchor: list[ast.Decl] = [d for d in decls if isinstance(d, ast.ParamDecl)]
    for kind in (ast.InputDecl, ast.ActionDecl, ast.DomainDecl, ast.Use):
        anchor = anchor or [d for d in decls if isinstance(d, kind)]
    block = "".join(line + "\n" for line in lines)
    if not anchor:
        return Edit(0, 0, block + "\n", order=0)
    pos = _line_end(text, anchor[-1].span.end_pos)
    if pos == len(text) and not text.endswith("\n"):
        block = "\n" + block
    if not any(isinstance(d, ast.ParamDecl) for d in decls):
        block = "\n" + block
    return Edit(pos, pos, block, order=0)


def new_fn(comp: Compilation, text: str, line: str) -> Edit:
    """Insert a `fn` line after the file's last `fn` (else after its params, which `new_params` adds to
    at the same place first), so a helper comes after everything its body may name."""
    decls = module_of(comp).decls
    fns = [d for d in decls if isinstance(d, ast.FnDecl) and d.span.file == comp.path]
    if not fns:
        edit = new_params(comp, text, [line])
        return Edit(edit.start, edit.end, edit.new, order=1)
    pos = _line_end(text, fns[-1].span.end_pos)
    lead = "" if text[pos - 1 : pos] == "\n" else "\n"
    return Edit(pos, pos, f"{lead}{line}\n", order=1)


def guard_block(comp: Compilation, text: str, sources: Sequence[str], target: str, pred: str,
                after: int = 0) -> Edit:
    """A `from` block of one line, `to target when pred`, before the file's first `from` block but the first
    `after` (earlier guards' blocks): it comes first among the lines of each of `sources` (guard.py)."""
    blocks = [d for d in module_of(comp).decls if isinstance(d, ast.FromBlock) and d.span.file == comp.path]
    head = f"    to {target} when "
    block = f"from {', '.join(sources)} {{\n{head}{wrap_condition(pred, len(head))};\n}}\n"
    if len(blocks) <= after:
        lead = "" if text.endswith("\n") or not text else "\n"
        return Edit(len(text), len(text), f"{lead}\n{block}")
    pos = _line_start(text, blocks[after].span.start_pos)
    # Comment lines just above the first block belong to it: the guard goes above them.
    while pos > 0:
        prev = _line_start(text, pos - 1)
        if not text[prev:pos].lstrip().startswith("//"):
            break
        pos = prev
    return Edit(pos, pos, block + "\n")


def _block_of(comp: Compilation, rule: ir.Rule) -> ast.FromBlock | None:
    for d in module_of(comp).decls:
        if isinstance(d, ast.FromBlock) and d.span.start_pos <= rule.span.start_pos < d.span.end_pos:
            return d
    return None


def new_rule(
    comp: Compilation, text: str, policy: ir.Policy, source: str, target: str, pred: str, order: int = 0
) -> Edit:
    """A `to` line after the source's last rule, or a new `from` block at the end of the file.

    A rule added inside a block of several sources would apply to all of them, so those get a new block.
    """
    path = comp.path
    own = [r for r in policy.rules if r.source == source and r.span.file == path]
    if own:
        last = max(own, key=lambda r: r.span.start_pos)
        block = _block_of(comp, last)
        if block is not None and len(block.sources) == 1:
            start = _line_start(text, last.span.start_pos)
            indent = text[start : last.span.start_pos]
            indent = indent if indent.strip() == "" else "    "
            pos = _line_end(text, last.span.end_pos)
            lead = "" if text[pos - 1 : pos] == "\n" else "\n"
            head = f"{indent}to {_aligned(block, target)} when "
            return Edit(pos, pos, f"{lead}{head}{wrap_condition(pred, len(head))};\n", order=order)
    lead = "" if text.endswith("\n") or not text else "\n"
    head = f"    to {target} when "
    body = f"{head}{wrap_condition(pred, len(head))};"
    return Edit(len(text), len(text), f"{lead}\nfrom {source} {{\n{body}\n}}\n", order=order)


def _aligned(block: ast.FromBlock, target: str) -> str:
    """The target name padded as the block's lines pad theirs (`idipsc fmt` lines up every `when` of a
    block), when they all do alike and the name fits; else as it is."""
    offsets = {r.pred.span.start_pos - r.span.start_pos for r in block.rules}
    width = offsets.pop() - len("to  when ") if len(offsets) == 1 else 0
    return target.ljust(width)


def apply(text: str, edits: Sequence[Edit]) -> str:
    """All edits at once (positions refer to the original text); overlapping replacements are a bug."""
    ordered = sorted(edits, key=lambda e: (e.start, e.end, e.order))
    out: list[str] = []
    pos = 0
    for e in ordered:
        if e.start < pos:
            raise EditError(f"overlapping edits at offset {e.start}")
        out.append(text[pos : e.start])
        out.append(e.new)
        pos = e.end
    out.append(text[pos:])
    return "".join(out)


def unified_diff(old: str, new: str, path: str) -> str:
    """The change as a unified diff (`a/PATH` → `b/PATH`), empty when nothing changed."""
    lines = difflib.unified_diff(
        old.splitlines(keepends=True),
        new.splitlines(keepends=True),
        fromfile=f"a/{path.lstrip('/')}",
        tofile=f"b/{path.lstrip('/')}",
    )
    return "".join(line if line.endswith("\n") else line + "\n\\ No newline at end of file\n" for line in lines)


def resketch(text: str, comp: Compilation, sketches: Sequence[tuple[str, str]], added: Sequence[str]) -> str:
    """`--keep-holes`: each filled predicate (its text) put back as its sketch (`P && ??`), and the `param`
    lines added for the fills dropped again."""
    policy = comp.policy
    assert policy is not None
    edits: list[Edit] = []
    done: set[int] = set()
    for filled, sketch in sketches:
        for r in policy.rules:
            span = r.pred_span
            if span.start_pos not in done and text[span.start_pos : span.end_pos] == filled:
                edits.append(Edit(span.start_pos, span.end_pos, sketch))
                done.add(span.start_pos)
                break
    out = apply(text, edits)
    for line in added:
        out = out.replace(line + "\n", "", 1)
    return out


__all__ = [
    "Edit",
    "EditError",
    "apply",
    "drop_params",
    "guard_block",
    "literal_unit",
    "module_of",
    "new_fn",
    "new_params",
    "new_rule",
    "param_default",
    "replace_predicate",
    "resketch",
    "rule_predicate",
    "unified_diff",
]
