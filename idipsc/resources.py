"""Locate the grammar and stdlib files, in an installed wheel or in a source checkout."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path


@functools.cache
def data_dir(name: str) -> Path:
    """The folder `grammar` or `stdlib`: inside the wheel (`idipsc/_data/NAME`) or at the checkout's top."""
    packaged = resources.files("idipsc") / "_data" / name
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parent.parent / name
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(f"idipsc is installed without its {name}/ folder (looked in {packaged} and {checkout})")


def grammar_text() -> str:
    return (data_dir("grammar") / "asp.lark").read_text(encoding="utf-8")


def stdlib_path(module: str) -> Path:
    return data_dir("stdlib") / f"{module}.asp"
