"""The comment that names a policy's properties in emitted code, which does not check them."""

from __future__ import annotations

import textwrap

from idipsc import ir
from idipsc.backend.common import comment_text


def claims_note(policy: ir.Policy, width: int = 96) -> list[str]:
    """Lines (no comment markers) naming the source's properties and counting its assumptions; [] without
    either. Emitted code ignores both: `idipsc verify` checks them against the source."""
    if not policy.properties and not policy.assumptions:
        return []
    names = ", ".join(comment_text(p.name) for p in policy.properties) or "none"
    n = len(policy.assumptions)
    text = (f"Properties stated in the source: {names}; {n} assumption{'' if n == 1 else 's'}. This code "
            "ignores them: `idipsc verify` checks them against the source.")
    return textwrap.wrap(text, width)


__all__ = ["claims_note"]
