"""Build emitted C with gcc as a shared library and call its step function through ctypes structs."""

from __future__ import annotations

import ctypes
import itertools
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from idipsc import ir
from idipsc.backend.c import emit_c, param_layout, state_layout
from idipsc.domain import InputSpec

GCC = shutil.which("gcc")
_BUILDS = itertools.count()
GXX = shutil.which("g++")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fno-fast-math",
          "-ffp-contract=off"]
FREESTANDING = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffreestanding", "-fsyntax-only"]


def run_gcc(args: Sequence[str], cwd: Path, compiler: str | None = GCC) -> None:
    """Run the compiler; a warning or error fails with its full output."""
    assert compiler is not None, "gcc is needed to test the C backend"
    proc = subprocess.run([compiler, *args], cwd=cwd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"{compiler} {' '.join(args)} failed:\n{proc.stdout}{proc.stderr}"


def _ctype(spec: InputSpec) -> Any:
    base: Any = ctypes.c_bool if spec.kind == "bool" else ctypes.c_double
    if spec.kind == "vec":
        base = ctypes.c_double * 2
    if spec.size is not None:
        base = base * spec.size
    return base


def _struct(name: str, fields: list[tuple[str, object]]) -> type[ctypes.Structure]:
    # An empty C struct is not C99: the backend gives it one `char unused_` member, and so does the mirror.
    return type(name, (ctypes.Structure,), {"_fields_": fields or [("unused_", ctypes.c_char)]})


class CPolicy:
    """An emitted policy compiled with the strict flags, called as `step(current, state) -> action name`."""

    def __init__(self, policy: ir.Policy, name: str, workdir: Path) -> None:
        self.policy = policy
        self.name = name
        header, source = emit_c(policy, name=name)
        (workdir / f"{name}.h").write_text(header)
        (workdir / f"{name}.c").write_text(source)
        fields = state_layout(policy, name)
        self.fields = fields
        probe = _probe_source(policy, name, fields, param_layout(policy, name))
        (workdir / "probe.c").write_text(probe)
        # A fresh file name per build: dlopen hands back an already loaded library for a path it knows.
        lib = workdir / f"lib{name}_{next(_BUILDS)}.so"
        run_gcc([*STRICT, "-fPIC", "-shared", "-o", lib.name, f"{name}.c", "probe.c", "-lm"], workdir)
        self.lib = ctypes.CDLL(str(lib))
        self.State = _struct("State", [(fields[s.name], _ctype(s)) for s in policy.domain.inputs])
        param_fields = param_layout(policy, name)
        self.Params = _struct("Params", [(param_fields[q.name], ctypes.c_double) for q in policy.params])
        self.param_fields = param_fields
        self._step = self.lib[f"{name}_step"]
        self._step.argtypes = [ctypes.c_int, ctypes.POINTER(self.State), ctypes.POINTER(self.Params)]
        self._step.restype = ctypes.c_int
        self._name = self.lib[f"{name}_action_name"]
        self._name.argtypes = [ctypes.c_int]
        self._name.restype = ctypes.c_char_p
        self.defaults = self.Params.in_dll(self.lib, f"{name}_default_params")
        self._check_layout()

    def _check_layout(self) -> None:
        """The ctypes mirror has the size and field offsets the C compiler gave the structs."""
        def probe(fn: str) -> int:
            f = self.lib[fn]
            f.restype = ctypes.c_size_t
            return int(f())

        assert probe("probe_state_size") == ctypes.sizeof(self.State)
        assert probe("probe_params_size") == ctypes.sizeof(self.Params)
        for k, spec in enumerate(self.policy.domain.inputs):
            assert probe(f"probe_state_offset_{k}") == getattr(self.State, self.fields[spec.name]).offset
        for k, q in enumerate(self.policy.params):
            assert probe(f"probe_params_offset_{k}") == getattr(self.Params, self.param_fields[q.name]).offset

    def action_name(self, index: int) -> str:
        raw: bytes = self._name(index)
        return raw.decode()

    def make_state(self, state: Mapping[str, Any]) -> ctypes.Structure:
        st = self.State()
        for spec in self.policy.domain.inputs:
            value = state[spec.name]
            field = self.fields[spec.name]
            if spec.kind == "vec" and spec.size is None:
                getattr(st, field)[:] = [float(v) for v in value]
            elif spec.kind == "vec":
                arr = getattr(st, field)
                for i, v in enumerate(value):
                    arr[i][:] = [float(x) for x in v]
            elif spec.size is not None:
                getattr(st, field)[:] = [bool(v) if spec.kind == "bool" else float(v) for v in value]
            else:
                setattr(st, field, bool(value) if spec.kind == "bool" else float(value))
        return st

    def make_params(self, params: Mapping[str, float] | None = None) -> ctypes.Structure:
        values = {**self.policy.default_params(), **(params or {})}
        return self.Params(**{self.param_fields[k]: v for k, v in values.items()})

    def step(self, current: str, state: Mapping[str, Any] | ctypes.Structure,
             params: ctypes.Structure | None = None) -> str:
        actions = self.policy.domain.actions
        st = state if isinstance(state, ctypes.Structure) else self.make_state(state)
        result = self._step(actions.index(current), ctypes.byref(st),
                            ctypes.byref(self.defaults if params is None else params))
        return actions[int(result)]


def _probe_source(policy: ir.Policy, name: str, fields: Mapping[str, str], params: Mapping[str, str]) -> str:
    lines = [f'#include "{name}.h"', "#include <stddef.h>",
             f"size_t probe_state_size(void) {{ return sizeof({name}_state_t); }}",
             f"size_t probe_params_size(void) {{ return sizeof({name}_params_t); }}"]
    for k, spec in enumerate(policy.domain.inputs):
        lines.append(f"size_t probe_state_offset_{k}(void) {{ return offsetof({name}_state_t, "
                     f"{fields[spec.name]}); }}")
    for k, q in enumerate(policy.params):
        lines.append(f"size_t probe_params_offset_{k}(void) {{ return offsetof({name}_params_t, "
                     f"{params[q.name]}); }}")
    # Prototypes first, so that -Wmissing-prototypes-style warnings cannot fire under -Wall -Wextra.
    protos = [ln.split("{")[0].rstrip() + ";" for ln in lines[2:]]
    return "\n".join([*lines[:2], *protos, *lines[2:]]) + "\n"


def check_compiles(policy: ir.Policy, name: str, workdir: Path) -> None:
    """Strict C99 compile, freestanding syntax check, and the header as C++ when g++ is there."""
    header, source = emit_c(policy, name=name)
    (workdir / f"{name}.h").write_text(header)
    (workdir / f"{name}.c").write_text(source)
    run_gcc([*STRICT, "-c", "-o", f"{name}.o", f"{name}.c"], workdir)
    run_gcc([*FREESTANDING, f"{name}.c"], workdir)
    if GXX is not None:
        run_gcc(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only", "-x", "c++",
                 f"{name}.h"], workdir, GXX)
