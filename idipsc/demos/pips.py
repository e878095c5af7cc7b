"""pips demonstrations (the C++ tool's JSON list of timesteps), read with their own domain or mapped."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.demos.validate import DEFAULT_DT, Array, Columns, describe_value, finish, input_error
from idipsc.diagnostics import Diagnostic, Severity
from idipsc.domain import Domain, InputSpec
from idipsc.fileio import write_atomic
from idipsc.units import Dim

# A pips file is one episode in time order. Each timestep maps a key to `{"name", "type", "dim", "value"}`;
# `start` is the action before the step (prev), `output` the one chosen (next). As pips itself does, a
# variable is known by its `name` field (`door_state` is stored under the name `DoorState`).
#
# Read with its own domain, a file declares one input per NUM/VEC/BOOL variable, `dim` [L, T, M] giving
# the dimension (pips has no angle dimension). Skipped, as pips skips them too or cannot use them: entries
# that are lists (`human_states`, poses of every human, of varying length), STATE variables other than
# start/output, and variables missing from some timesteps (`free_path` in part of nice_dipr/merged.json).
# `pips_domain` says which were skipped and why. Time is `t = index * 0.1 s` unless a NUM variable named
# `t`, `time` or `stamp` with dimension [0, 1, 0] gives it.
#
# Mapped onto another domain (`target_domain`), a variable map names for each pips variable the input (or
# array element) it fills: `"front_p": "human_pos[0]"`; a bool input may come from a number with a
# threshold: `"DoorState": "door_open > 1"`. For the socnav domain the built-in map `PIPS_SOCNAV_MAP` is
# used by default, with these assumptions, all checked against tests/data/pips:
# - `front_p`, `fLeft_p`, `fRight_p` (and `_v`) are the humans ahead in the robot's lane, front-left and
#   front-right, in the robot frame; they fill slots 0, 1, 2 of `human_pos`/`human_vel` (`humanA/B/C_*`,
#   the nearest three ahead in pips' later recorder, fill the same slots).
# - An empty slot is stored by pips as a far-away position: the world point (~10424.8, ~9530.7) seen from
#   the robot, so its robot-frame value varies, always more than 14 km away (real humans are within 6 m,
#   and its velocity is garbage, not zero). A slot more than 1 km away is absent: `human_present` false,
#   position (100, 0) m and velocity 0, as socnav stores absent humans.
# - `DoorState` > 1 means open: pips' door-repaired policies go GoAlone -> Halt only when `DoorState <
#   2` near `DoorPose` and Halt -> GoAlone when `DoorState > 1`. Where a file has no `DoorPose` (all the
#   shipped files), there is no door: `door_open` true and `door_pos` (100, 0) m.
# - pips records no robot velocity in these files: `robot_vel` is (0, 0) unless a `robot_vel` variable
#   exists. Defaults used for a file are reported as warnings.
PIPS_SOCNAV_MAP: Mapping[str, str] = {
    "front_p": "human_pos[0]", "fLeft_p": "human_pos[1]", "fRight_p": "human_pos[2]",
    "front_v": "human_vel[0]", "fLeft_v": "human_vel[1]", "fRight_v": "human_vel[2]",
    "humanA_p": "human_pos[0]", "humanB_p": "human_pos[1]", "humanC_p": "human_pos[2]",
    "humanA_v": "human_vel[0]", "humanB_v": "human_vel[1]", "humanC_v": "human_vel[2]",
    "goal": "goal", "target": "target", "robot_vel": "robot_vel",
    "DoorState": "door_open > 1", "DoorPose": "door_pos",
}
ABSENT_BEYOND = 1000.0  # m: a human slot farther than this is pips' "empty slot" sentinel
# Read with their own domain, the `del_*` recordings are in the world frame: the robot's position and
# heading (radians, stored without an angle dimension) are these inputs. Synthesis reads every other
# position relative to them (synth.enumerate.RobotFrame).
PIPS_ROBOT_POSES: tuple[tuple[str, str], ...] = (("bot_pose", "bot_theta"), ("robot_pose", "robot_theta"))
# A pips position and the velocity recorded for the same slot (`front_p`/`front_v`, `target_pose`/
# `target_vel`): an empty slot's velocity is garbage too, so both are guarded by the position.
PIPS_VELOCITY_SUFFIXES: tuple[tuple[str, str], ...] = (("_p", "_v"), ("_pose", "_vel"))


def robot_pose_inputs(domain: Domain) -> tuple[str, str] | None:
    """(position, heading) inputs of a world-frame pips domain, or None (a robot-frame or other domain)."""
    for pos, heading in PIPS_ROBOT_POSES:
        p, h = domain.input(pos), domain.input(heading)
        if p is not None and h is not None and p.kind == "vec" and p.size is None and h.kind == "num":
            return pos, heading
    return None


def velocity_of(domain: Domain, position: str) -> str | None:
    """The velocity input recorded with a position input (pips naming), if the domain has it."""
    for p_suffix, v_suffix in PIPS_VELOCITY_SUFFIXES:
        if position.endswith(p_suffix):
            name = position[: -len(p_suffix)] + v_suffix
            spec = domain.input(name)
            if spec is not None and spec.kind == "vec":
                return name
    return None
FAR = (100.0, 0.0)  # m: where socnav puts absent humans and missing doors
_TYPES = {"NUM": "num", "VEC": "vec", "BOOL": "bool"}
_TIME_NAMES = ("t", "time", "stamp")
_TARGET = re.compile(r"\s*([A-Za-z_]\w*)\s*(?:\[\s*(\d+)\s*\])?\s*(?:>\s*([-+0-9.eE]+))?\s*")


@dataclass(frozen=True)
class PipsFile:
    """A parsed pips file: its own domain, the variables skipped (name -> why), and the raw timesteps."""

    domain: Domain
    skipped: dict[str, str]
    steps: list[dict[str, object]]
    time_var: str | None


def _load(path: str | Path) -> list[dict[str, object]]:
    file = str(path)
    try:
        raw = json.loads(Path(path).read_bytes())
    except OSError as exc:
        raise input_error(file, f"cannot read the file: {exc.strerror or exc}") from None
    except (ValueError, RecursionError) as exc:
        raise input_error(file, f"not valid JSON: {exc}",
                          hint="pips files are one JSON list of timesteps") from None
    if not isinstance(raw, list) or not all(isinstance(s, dict) for s in raw):
        raise input_error(file, "not a pips demonstration file: the top level should be a list of timestep "
                                "objects", hint="idips demonstrations are .mcap or .jsonl files")
    return raw


def _entries(step: dict[str, object]) -> dict[str, dict[str, object]]:
    """A timestep's variables by their pips name (the `name` field), lists left out."""
    out: dict[str, dict[str, object]] = {}
    for key, entry in step.items():
        if isinstance(entry, dict):
            name = entry.get("name", key)
            out[name if isinstance(name, str) else key] = entry
    return out


def _action(step: dict[str, object], key: str, file: str, i: int) -> str:
    entry = step.get(key)
    value = entry.get("value") if isinstance(entry, dict) else None
    if not isinstance(value, str):
        raise input_error(file, f"the timestep has no {key!r} action", unit="timestep", number=i + 1,
                          hint="pips timesteps carry `start` (the action before) and `output` (the choice)")
    return value


def _dim(entry: dict[str, object]) -> Dim | None:
    d = entry.get("dim")
    if isinstance(d, list) and len(d) == 3 and all(isinstance(k, int) and not isinstance(k, bool) for k in d):
        return Dim.of(L=d[0], T=d[1], M=d[2])
    return None


def pips_domain(path: str | Path) -> PipsFile:
    """A pips file's own domain (see the module docstring for what is skipped)."""
    file = str(path)
    steps = _load(path)
    if not steps:
        raise input_error(file, "the file holds no timesteps")
    per_step = [_entries(s) for s in steps]
    skipped: dict[str, str] = {}
    for key, entry in steps[0].items():
        if isinstance(entry, list):
            skipped[key] = "a list (of poses), not a fixed-size input"
    inputs: list[InputSpec] = []
    for name, entry in per_step[0].items():
        if name in ("start", "output"):
            continue
        kind = _TYPES.get(str(entry.get("type")))
        dim = _dim(entry)
        if kind is None or dim is None:
            why = f"type {entry.get('type')!r} is not NUM, VEC or BOOL" if kind is None else "bad dim"
            skipped[name] = why
            continue
        having = sum(1 for e in per_step if name in e)
        if having != len(steps):
            skipped[name] = f"present in only {having} of {len(steps)} timesteps"
            continue
        if any(e[name].get("type") != entry.get("type") or _dim(e[name]) != dim for e in per_step):
            skipped[name] = "its type or dim changes between timesteps"
            continue
        inputs.append(InputSpec(name, kind, dim))  # type: ignore[arg-type]
    for e in per_step[1:]:
        for name in e:
            if name not in per_step[0] and name not in skipped:
                having = sum(1 for x in per_step if name in x)
                skipped[name] = f"present in only {having} of {len(steps)} timesteps"
    actions: list[str] = []
    for i, s in enumerate(steps):
        for key in ("start", "output"):
            a = _action(s, key, file, i)
            if a not in actions:
                actions.append(a)
    time_var = next((s.name for s in inputs if s.name in _TIME_NAMES and s.kind == "num"
                     and s.dim == Dim.of(T=1)), None)
    return PipsFile(Domain("pips", tuple(actions), tuple(inputs)), skipped, steps, time_var)


def _number(x: object) -> float | None:
    """`x` as a float if it is a JSON number a float can hold (not a bool, not 1e400 written as an integer)."""
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return None
    try:
        return float(x)
    except OverflowError:
        return None


def _value(spec_kind: str, entry: dict[str, object], name: str, file: str, i: int) -> object:
    """A variable's value at timestep i, checked: of its kind, and finite (pips stores no NaN)."""
    v = entry.get("value")
    if spec_kind == "bool":
        ok, numbers = isinstance(v, bool), []
    else:
        items = [v] if spec_kind == "num" else v if isinstance(v, list) and len(v) == 2 else [None]
        numbers = [_number(x) for x in items]
        ok = None not in numbers
    if not ok:
        raise input_error(file, f"variable {name} should be {spec_kind.upper()}, got {describe_value(v)}",
                          unit="timestep", number=i + 1)
    if not all(math.isfinite(x) for x in numbers if x is not None):
        raise input_error(file, f"variable {name} is not finite: {describe_value(v)}", unit="timestep",
                          number=i + 1, hint="values must be finite numbers; pips stores an absent human far "
                                             "away, never as NaN or infinity")
    return v if spec_kind == "bool" else numbers[0] if spec_kind == "num" else numbers


def read_varmap(path: str | Path) -> dict[str, str]:
    """A variable map file: a JSON object, or a TOML table (`[varmap]` or top level), pips name -> input."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
        if file.endswith(".toml"):
            import tomllib

            raw: object = tomllib.loads(text)
            if isinstance(raw, dict) and isinstance(raw.get("varmap"), dict):
                raw = raw["varmap"]
        else:
            raw = json.loads(text)
    except (OSError, ValueError, RecursionError) as exc:
        raise input_error(file, f"cannot read the variable map: {exc}",
                          hint='a JSON object like {"front_p": "human_pos[0]"}') from None
    if not isinstance(raw, dict) or not all(isinstance(v, str) for v in raw.values()):
        raise input_error(file, "the variable map should map pips names to input names (strings)")
    for src, dst in raw.items():
        m = _TARGET.fullmatch(dst)
        if m is None or (m.group(3) is not None and _threshold(m.group(3)) is None):
            raise input_error(file, f"the variable map sends {src} to {dst!r}, which is not INPUT, INPUT[i] or "
                                    "INPUT > NUMBER", hint='e.g. "front_p": "human_pos[0]", "DoorState": '
                                                           '"door_open > 1"')
    return dict(raw)


def _threshold(text: str) -> float | None:
    """The NUMBER of a map target `INPUT > NUMBER`, if it is a finite number."""
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _mapped(pf: PipsFile, file: str, varmap: Mapping[str, str], want: Domain,
            notes: list[Diagnostic] | None) -> Examples:
    n = len(pf.steps)
    cols: dict[str, Array] = {
        s.name: np.zeros((n, *s.shape), dtype=np.bool_ if s.kind == "bool" else np.float64)
        for s in want.inputs}
    filled: dict[str, np.ndarray] = {s.name: np.zeros(s.size or 1, dtype=np.bool_) for s in want.inputs}
    per_step = [_entries(s) for s in pf.steps]
    keys = {k: (e.get("name") if isinstance(e.get("name"), str) else k)
            for k, e in pf.steps[0].items() if isinstance(e, dict)}
    for src, dst in varmap.items():
        name = src if src in per_step[0] else keys.get(src)
        if name is None or name not in per_step[0]:
            continue  # the map may name variables this file lacks (e.g. DoorPose)
        m = _TARGET.fullmatch(dst)
        spec = want.input(m.group(1)) if m else None
        if m is None or spec is None:
            raise input_error(file, f"the variable map sends {src} to {dst!r}, which is not an input of "
                                    f"domain {want.name!r}", code="domain-mismatch",
                              hint=f"its inputs: {', '.join(s.name for s in want.inputs)}")
        slot = int(m.group(2)) if m.group(2) is not None else None
        if (slot is None) != (spec.size is None) or (slot is not None and slot >= (spec.size or 0)):
            raise input_error(file, f"{dst!r} does not name one value of input {spec.name} ({spec.kind}"
                                    f"{f'[{spec.size}]' if spec.size else ''})", code="domain-mismatch")
        threshold = _threshold(m.group(3)) if m.group(3) is not None else None
        if m.group(3) is not None and threshold is None:
            raise input_error(file, f"the variable map sends {src} to {dst!r}, whose threshold is not a number",
                              code="domain-mismatch")
        src_kind = _TYPES.get(str(per_step[0][name].get("type")))
        need = "num" if threshold is not None else spec.kind
        if src_kind != need:
            raise input_error(file, f"pips variable {name} is {src_kind} but {dst!r} needs a {need}",
                              code="domain-mismatch")
        values = [_value(need, e[name], name, file, i) if name in e else None for i, e in enumerate(per_step)]
        if any(v is None for v in values):
            raise input_error(file, f"pips variable {name} is missing from some timesteps",
                              code="domain-mismatch")
        if threshold is not None:
            arr: Array = np.array(values, dtype=np.float64) > threshold
        elif spec.kind == "bool":
            arr = np.array(values, dtype=np.bool_)
        else:
            arr = np.array(values, dtype=np.float64)
        target = cols[spec.name]
        if slot is None:
            target[...] = arr.reshape(target.shape)
        else:
            target[:, slot] = arr.reshape(target[:, slot].shape)
        filled[spec.name][slot or 0] = True
    _obstacle_lists(pf, file, want, cols, filled)
    defaults = _socnav_defaults(cols, filled, file, notes) if want.name == "socnav" else []
    missing = [s.name for s in want.inputs if not filled[s.name].all() and s.name not in defaults]
    if missing:
        raise input_error(file, f"no pips variable fills input(s) {', '.join(missing)} of domain "
                                f"{want.name!r}",
                          code="domain-mismatch", hint="name the pips variable for each with --varmap")
    return _examples(pf, file, want, cols, notes)


# What pips stores for "no obstacle here": a fixed far-away point, which never blocks a straight path.
PIPS_EMPTY_POSE = (10424.828125, 9530.740234375)


def _obstacle_lists(pf: PipsFile, file: str, want: Domain, cols: dict[str, Array],
                    filled: dict[str, np.ndarray]) -> None:
    """Fill an array input `NAME[N]: vec[m]` from pips' list-valued `NAME` (`human_states`: poses of every
    human), padding with pips' own empty pose; that is what `import-pips` declares for StraightFreePathLength."""
    for spec in want.inputs:
        if spec.kind != "vec" or spec.size is None or filled[spec.name].all():
            continue
        raw = [step.get(spec.name) for step in pf.steps]
        if not all(isinstance(r, list) for r in raw):
            continue
        out = cols[spec.name]
        out[...] = PIPS_EMPTY_POSE
        for i, poses in enumerate(raw):
            assert isinstance(poses, list)
            if len(poses) > spec.size:
                raise input_error(file, f"timestep {i + 1} lists {len(poses)} {spec.name}, more than the "
                                  f"{spec.size} slots of input {spec.name}[{spec.size}]", code="domain-mismatch",
                                  hint=f"import the policy with --obstacles {spec.name}[{len(poses)}] or more")
            for j, item in enumerate(poses):
                pose = item.get("pose") if isinstance(item, dict) else None
                xy = [_number(x) for x in pose] if isinstance(pose, list) and len(pose) == 2 else [None]
                if None in xy or not all(math.isfinite(x) for x in xy if x is not None):
                    raise input_error(file, f"{spec.name}[{j}] has no [x, y] pose of finite numbers, got "
                                            f"{describe_value(pose)}", unit="timestep", number=i + 1,
                                      code="bad-demos")
                out[i, j] = xy
        filled[spec.name][...] = True


def _socnav_defaults(cols: dict[str, Array], filled: dict[str, np.ndarray], file: str,
                     notes: list[Diagnostic] | None) -> list[str]:
    """socnav's absent-human sentinels and missing-door defaults (module docstring); the inputs defaulted."""
    said: list[str] = []
    if "human_pos" in cols and "human_present" in cols and not filled["human_present"].all():
        pos, vel = cols["human_pos"], cols.get("human_vel")
        present = (np.hypot(pos[..., 0], pos[..., 1]) < ABSENT_BEYOND) & filled["human_pos"][None, :]
        pos[~present] = FAR
        if vel is not None:
            vel[~present] = 0.0
        cols["human_present"][...] = present
        said += ["human_present", "human_pos", "human_vel"]  # unfilled slots are empty slots
    if "door_pos" in cols and "door_open" in cols and not filled["door_pos"].all():
        cols["door_open"][...] = True
        cols["door_pos"][...] = FAR
        said += ["door_open", "door_pos"]
        _warn(notes, file, "no door position in the file: no door (door_open true, door_pos (100, 0) m)")
    if "robot_vel" in cols and not filled["robot_vel"].all():
        said.append("robot_vel")
        _warn(notes, file, "no robot velocity in the file: robot_vel is (0, 0) m/s")
    return said


def _warn(notes: list[Diagnostic] | None, file: str, message: str) -> None:
    if notes is not None:
        notes.append(Diagnostic("bad-demos", message, None, severity=Severity.WARNING, location=file))


def _examples(pf: PipsFile, file: str, domain: Domain, inputs: dict[str, Array],
              notes: list[Diagnostic] | None) -> Examples:
    n = len(pf.steps)
    index = {a: i for i, a in enumerate(domain.actions)}
    prev, nxt = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    for i, s in enumerate(pf.steps):
        for key, out in (("start", prev), ("output", nxt)):
            a = _action(s, key, file, i)
            if a not in index:
                raise input_error(file, f"action {a!r} is not an action of domain {domain.name!r}",
                                  code="domain-mismatch", unit="timestep", number=i + 1,
                                  hint=f"its actions are {', '.join(domain.actions)}")
            out[i] = index[a]
    t = np.arange(n, dtype=np.float64) * DEFAULT_DT
    if pf.time_var is not None:
        t = np.array([_value("num", _entries(s)[pf.time_var], pf.time_var, file, i)
                      for i, s in enumerate(pf.steps)], dtype=np.float64)
    source = f"pips:{Path(file).stem}"
    cols = Columns(inputs, prev, nxt, np.zeros(n, dtype=np.int64), t, np.ones(n), [source] * n, None)
    return finish(domain, cols, file, "timestep", salvage=False, notes=notes)


def read_pips(path: str | Path, varmap: Mapping[str, str] | None = None, target_domain: Domain | None = None,
              *, notes: list[Diagnostic] | None = None) -> Examples:
    """Read a pips file: over its own domain, or mapped onto `target_domain` (socnav: PIPS_SOCNAV_MAP)."""
    file = str(path)
    pf = pips_domain(path)
    if target_domain is None and varmap is None:
        d = pf.domain
        per_step = [_entries(s) for s in pf.steps]
        cols: dict[str, Array] = {}
        for spec in d.inputs:
            vals = [_value(spec.kind, e[spec.name], spec.name, file, i) for i, e in enumerate(per_step)]
            cols[spec.name] = np.array(vals, dtype=np.bool_ if spec.kind == "bool" else np.float64)  # type: ignore[assignment]
        return _examples(pf, file, d, cols, notes)
    want = target_domain if target_domain is not None else pf.domain
    if varmap is None:
        varmap = PIPS_SOCNAV_MAP if want.name == "socnav" else {s.name: s.name for s in want.inputs}
    # The names `pips_text` writes fill their inputs first, so that a file idipsc wrote reads back whole
    # (its humans, its door); the map's own entries come after, and win where both fill an input.
    return _mapped(pf, file, {**_written_names(pf, want), **varmap}, want, notes)


def _written_names(pf: PipsFile, want: Domain) -> dict[str, str]:
    """The file's variables named as `pips_text` names the inputs of `want`: NAME, and NAME_j for slot j."""
    have = _entries(pf.steps[0])
    out: dict[str, str] = {}
    for spec in want.inputs:
        names = [(spec.name, spec.name)] if spec.size is None else [
            (f"{spec.name}_{j}", f"{spec.name}[{j}]") for j in range(spec.size)]
        out.update((src, dst) for src, dst in names if src in have)
    return out


def pips_text(examples: Examples) -> str:
    """Examples as a pips file (one list of timesteps); array inputs become NAME_0, NAME_1, ..."""
    d = examples.domain
    steps: list[dict[str, object]] = []
    for i in range(len(examples)):
        step: dict[str, object] = {}
        for spec in d.inputs:
            if spec.dim.A != 0 or any(k.denominator != 1 for k in spec.dim.exponents()):
                raise ValueError(f"input {spec.name}: pips dimensions are integer [L, T, M] only")
            dim = [int(spec.dim.L), int(spec.dim.T), int(spec.dim.M)]
            kind = {"num": "NUM", "vec": "VEC", "bool": "BOOL"}[spec.kind]
            value = examples.inputs[spec.name][i].tolist()
            parts = [(spec.name, value)] if spec.size is None else [
                (f"{spec.name}_{j}", v) for j, v in enumerate(value)]
            for name, v in parts:
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"input {spec.name} is not finite")
                step[name] = {"dim": dim, "type": kind, "name": name, "value": v}
        step["start"] = {"dim": [0, 0, 0], "type": "STATE", "name": "start",
                         "value": d.actions[examples.prev[i]]}
        step["output"] = {"dim": [0, 0, 0], "type": "STATE", "name": "output",
                          "value": d.actions[examples.next[i]]}
        steps.append(step)
    return json.dumps(steps, allow_nan=False)


def write_pips(path: str | Path, examples: Examples) -> None:
    """Write examples as a pips file, atomically (time, episodes, weights and sources are not kept)."""
    write_atomic(path, pips_text(examples))
