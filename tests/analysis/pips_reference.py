"""An independent float32 re-implementation of pips' interpreter (visitors/interp_visitor.cpp and
ast/library_functions.cpp at pips' social_nav branch), one timestep at a time, to check the importer."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

f32 = np.float32
EPS = f32(1e-6)  # geometry::kEpsilon
TWO_PI = f32(2 * np.pi)


def _var(step: dict[str, Any], name: str) -> Any:
    for entry in step.values():
        if isinstance(entry, dict) and entry.get("name") == name:
            v = entry["value"]
            return np.array(v, dtype=f32) if isinstance(v, list) else f32(v)
    raise KeyError(name)


def _norm(v: np.ndarray) -> np.float32:
    return f32(np.sqrt(f32(v[0] * v[0] + v[1] * v[1])))


def free_path(end: np.ndarray, step: dict[str, Any]) -> np.float32:
    """StraightFreePathLength: the robot's free path straight ahead among the obstacles (human_states)."""
    length = f32(0.5) * f32(1.0) - f32(0.0) + f32(0.4)
    width = f32(0.5) * f32(0.44) + f32(0.4)
    fpl = _norm(end)
    for obstacle in step.get("human_states", []):
        p = np.array(obstacle["pose"], dtype=f32)
        if abs(p[1]) > width or p[0] <= 0:
            continue
        fpl = min(fpl, f32(p[0] - length))
    if fpl == _norm(end):
        fpl = f32(9999)
    return f32(0) if fpl < 0 else fpl


def evaluate(node: dict[str, Any], step: dict[str, Any], fixed: bool = False) -> Any:
    """A pips tree's value on one timestep; `fixed` gives Norm, SqDist, Cross and Gt/Lt their intended
    meanings (as `--semantics fixed` does)."""
    kind = node["node"]
    if kind in ("Feature", "Param"):
        return evaluate(node["value"], step, fixed)
    if kind == "Num":
        return f32(node["value"])
    if kind == "Bool":
        return bool(node["value"])
    if kind == "Var":
        return _var(step, node["name"])
    if kind == "UnOp":
        x = evaluate(node["input"], step, fixed)
        op = node["op"]
        if op == "StraightFreePathLength":
            return free_path(x, step)
        if op == "Norm":
            return _norm(x) if fixed else f32(_norm(x) ** 2)
        ops = {"VecX": lambda: x[0], "VecY": lambda: x[1], "Abs": lambda: abs(x), "Not": lambda: not x,
               "Angle": lambda: f32(np.arctan2(x[1], x[0])), "NormSq": lambda: f32(_norm(x) ** 2)}
        return ops[op]()
    op = node["op"]
    a = evaluate(node["left"], step, fixed)
    if op in ("And", "&&"):
        return bool(a) and bool(evaluate(node["right"], step, fixed))
    if op in ("Or", "||"):
        return bool(a) or bool(evaluate(node["right"], step, fixed))
    b = evaluate(node["right"], step, fixed)
    if op in ("Gt", ">"):
        return bool(a > b) if fixed else bool(a - b > EPS)
    if op in ("Lt", "<"):
        return bool(a < b) if fixed else bool(a - b < -EPS)
    if op == "Plus":
        return a + b
    if op == "SqDist":
        d = _norm(a - b)
        return f32(d * d) if fixed else d
    if op == "AngleDist":
        angle = f32(a - b)
        return abs(f32(angle - TWO_PI * np.rint(angle / TWO_PI)))
    if op == "Cross":
        return f32(a[0] * b[1] - a[1] * b[0]) if fixed else f32(a[0] * b[1] + a[1] * b[0])
    raise ValueError(f"operator {op} is not in the reference")


def decisions(folder: Path, steps: list[dict[str, Any]], order: list[tuple[str, str]],
              fixed: bool = False) -> list[str]:
    """Open loop: for each timestep, the first predicate out of `start` (in `order`) that holds, else stay."""
    trees = {(s, t): json.loads((folder / f"{s}_{t}.json").read_text()) for s, t in order}
    out = []
    for step in steps:
        current = step["start"]["value"]
        nxt = current
        for s, t in order:
            if s == current and evaluate(trees[(s, t)], step, fixed):
                nxt = t
                break
        out.append(nxt)
    return out
