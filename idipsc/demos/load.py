"""One entry point for every demonstration format, chosen by the file's extension (DEMOS.md)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from idipsc.demos.examples import Examples, concat
from idipsc.demos.jsonl import read_jsonl, write_jsonl
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.demos.pips import read_pips, write_pips
from idipsc.demos.ros2 import read_ros2
from idipsc.demos.validate import conform, input_error
from idipsc.demos.window import window as window_examples
from idipsc.diagnostics import Diagnostic
from idipsc.domain import Domain

DEMO_EXTENSIONS = (".mcap", ".jsonl", ".json")


def is_demo_file(path: str | Path) -> bool:
    return Path(path).suffix.lower() in DEMO_EXTENSIONS


def load_demos(path: str | Path, domain: Domain | None, *, salvage: bool = False,
               varmap: Mapping[str, str] | None = None, window: int | None = None,
               mapping: Path | None = None, notes: list[Diagnostic] | None = None) -> Examples:
    """Read one demonstration file: `.mcap` (idips demonstrations, or with `mapping` a ROS 2 bag),
    `.jsonl`, or `.json` (pips, mapped with `varmap`). With `domain`, the examples are checked against
    it and returned over it. `window` keeps only the examples near action changes (see window.py).
    Warnings (what `salvage` kept, defaults filled in) are appended to `notes`.
    """
    file = str(path)
    ext = Path(path).suffix.lower()
    if ext not in DEMO_EXTENSIONS:
        raise input_error(file, f"unknown demonstration format {ext or '(no extension)'!r}",
                          hint="demonstrations are .mcap, .jsonl or pips .json files")
    if varmap is not None and ext != ".json":
        raise input_error(file, "a variable map (--varmap) applies to pips .json files only")
    if mapping is not None and ext != ".mcap":
        raise input_error(file, "a ROS 2 mapping (--mapping) applies to .mcap bags only")
    if ext == ".mcap":
        ex = (read_ros2(path, mapping, domain, salvage=salvage, notes=notes) if mapping is not None
              else read_mcap(path, domain, salvage=salvage, notes=notes))
    elif ext == ".jsonl":
        ex = read_jsonl(path, domain, salvage=salvage, notes=notes)
    else:
        ex = read_pips(path, varmap, domain, notes=notes)
        if domain is not None:
            ex = conform(ex, domain, file, "timestep")
    return ex if window is None else window_examples(ex, window)


def load_many(paths: Sequence[str | Path], domain: Domain | None, *, salvage: bool = False,
              varmap: Mapping[str, str] | None = None, window: int | None = None,
              mapping: Path | None = None, notes: list[Diagnostic] | None = None) -> Examples:
    """Several files as one set of examples (episodes kept apart). Without `domain`, the first file's
    domain is used for the rest, so that e.g. del_1.json … del_4.json load together."""
    if not paths:
        raise ValueError("load_many needs at least one file")
    parts: list[Examples] = []
    want = domain
    for p in paths:
        ex = load_demos(p, want, salvage=salvage, varmap=varmap, mapping=mapping, notes=notes)
        want = want or ex.domain
        parts.append(ex)
    ex = concat(parts) if len(parts) > 1 else parts[0]
    return ex if window is None else window_examples(ex, window)


def save_demos(path: str | Path, examples: Examples, *, compression: str = "zstd") -> None:
    """Write examples in the format the extension names (atomically): .mcap, .jsonl or pips .json."""
    ext = Path(path).suffix.lower()
    if ext == ".mcap":
        write_mcap(path, examples, compression=compression)
    elif ext == ".jsonl":
        write_jsonl(path, examples)
    elif ext == ".json":
        write_pips(path, examples)
    else:
        raise ValueError(f"unknown demonstration format {ext!r}: use .mcap, .jsonl or .json")
