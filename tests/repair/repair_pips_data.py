"""pips demonstrations over an imported pips policy's domain (obstacle list included, as read_pips gives it)."""

from __future__ import annotations

from pathlib import Path

from idipsc.demos.examples import Examples
from idipsc.demos.pips import read_pips
from idipsc.domain import Domain

PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"  # bundled, see its README


def pips_examples(path: str | Path, domain: Domain) -> Examples:
    """A pips file read onto an imported policy's domain; the reader fills `human_states[N]` itself."""
    return read_pips(path, target_domain=domain)
