"""The command line: the only package that prints or exits. One module per command group."""

from __future__ import annotations

from idipsc.cli.base import main

# Each command module registers itself on `main` when imported.
# (command modules are imported below as they are added)

__all__ = ["main"]
