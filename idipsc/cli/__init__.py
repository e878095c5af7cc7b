"""The command line: the only package that prints or exits. One module per command group."""

from __future__ import annotations

from idipsc.cli.base import main

# Command name → the module that defines it. Modules are imported only when their command runs (or for
# `--help`), so `idipsc check` starts without z3, pymunk, matplotlib or the web server.
main.lazy.update({
    "check": "idipsc.cli.check",
    "fmt": "idipsc.cli.fmt",
    "emit": "idipsc.cli.emit",
    "demos": "idipsc.cli.demos",
    "import-pips": "idipsc.cli.import_pips",
    "synth": "idipsc.cli.synth",
    "repair": "idipsc.cli.repair",
    "sim": "idipsc.cli.sim",
    "record": "idipsc.cli.sim",
    "eval": "idipsc.cli.eval",
    "experiment": "idipsc.cli.eval",
    "demo": "idipsc.cli.eval",
    "teach": "idipsc.cli.teach",
    "verify": "idipsc.cli.verify",
})

__all__ = ["main"]
