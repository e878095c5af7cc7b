"""Report pieces: the targets checked against measurements, markdown pages, and JSON beside them."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from idipsc.fileio import write_atomic


@dataclass(frozen=True, slots=True)
class Check:
    """One target of the issue: what was claimed, what we measured, and whether it holds."""

    claim: str
    measured: str
    ok: bool

    def to_dict(self) -> dict[str, Any]:
        return {"claim": self.claim, "measured": self.measured, "ok": self.ok}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Check:
        return Check(str(d["claim"]), str(d["measured"]), bool(d["ok"]))


def _clean(x: Any) -> Any:
    # JSON has no NaN or infinity: write them as null so every reader can load the file.
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def dump_json(path: Path, data: Any) -> None:
    write_atomic(path, json.dumps(_clean(data), indent=1, sort_keys=True) + "\n")


def code_block(text: str, lang: str = "") -> str:
    return f"```{lang}\n{text.rstrip()}\n```\n"


def checks_table(checks: Sequence[Check]) -> str:
    lines = ["| target | measured | met |", "|---|---|---|"]
    lines += [f"| {c.claim} | {c.measured} | {'yes' if c.ok else '**no**'} |" for c in checks]
    return "\n".join(lines) + "\n"


def write_markdown(
    path: Path,
    title: str,
    paper: str,
    body: str,
    pngs: Sequence[Path],
    checks: Sequence[Check],
    policies: Sequence[tuple[str, str]],
) -> None:
    """DIR/NAME.md: the paper's result, our table and figures, the targets, the policies as .asp."""
    parts = [f"# {title}\n"] + ([f"**Paper:** {paper}\n"] if paper else [])
    if body:
        parts += ["## Ours\n", body]
    if pngs:
        parts.append("## Figures\n")
        parts += [f"![{p.stem}]({p.name})\n" for p in pngs]
    if checks:
        parts += ["## Targets\n", checks_table(checks)]
    if policies:
        parts.append("## Policies\n")
        for head, block in policies:
            parts += [f"### {head}\n", block]
    write_atomic(path, "\n".join(parts))
