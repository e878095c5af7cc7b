"""LDIPS feature enumeration: dimension-correct numeric expressions over the inputs, pruned by value."""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis import vector
from idipsc.demos.examples import Examples
from idipsc.domain import InputSpec
from idipsc.prims import TWO_PI
from idipsc.units import ANGLE, DIMENSIONLESS, Dim

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

# Operator names a features file may list. "x"/"y" take vector components, "v+", "v-", "vneg" build
# vectors, the rest are the prelude's functions and scalar arithmetic.
ALL_OPS = ("x", "y", "norm", "angle", "dist", "dot", "cross", "abs", "sq", "angle_diff",
           "v+", "v-", "vneg", "+", "-", "*", "/")
# `sq` is left out by default: on the examples it orders values exactly like `abs`, so it never adds a
# threshold partition that `abs` lacks (the rank pruning below would drop it anyway).
DEFAULT_OPS = tuple(op for op in ALL_OPS if op != "sq")


class FeatureSpecError(ValueError):
    """A features file that cannot be used (unknown input or operator, bad TOML)."""


@dataclass(frozen=True)
class FeatureSpec:
    """Which inputs (whole names or single elements `human_pos[0]`) and operators enumeration may use."""

    inputs: tuple[str, ...] | None = None  # None: every input
    ops: tuple[str, ...] = DEFAULT_OPS

    def allows_input(self, name: str, index: int | None) -> bool:
        if self.inputs is None:
            return True
        return name in self.inputs or (index is not None and f"{name}[{index}]" in self.inputs)


def load_feature_spec(path: str | Path, text: str | None = None) -> FeatureSpec:
    """Read a features file (`--features FILE`): TOML with two optional keys.

    ```toml
    # the roots: whole inputs or single elements of array inputs; default every input
    inputs = ["human_pos[0]", "human_pos[1]", "robot_vel", "door_open"]
    # the operators, from ALL_OPS; default DEFAULT_OPS (all but `sq`)
    ops = ["x", "y", "norm", "dist", "v-", "angle", "angle_diff"]
    ```
    `x`/`y` are the vector components, `v+`/`v-`/`vneg` vector sums, differences and negation (of inputs
    only), `+ - * /` scalar arithmetic (with a scalar input on one side), the rest the prelude's functions.
    Bool inputs listed in `inputs` (or all, by default) are atoms with their negations.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8") if text is None else text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise FeatureSpecError(f"{path}: {exc}") from exc
    unknown = sorted(set(data) - {"inputs", "ops"})
    if unknown:
        raise FeatureSpecError(f"{path}: unknown keys {', '.join(unknown)} (expected `inputs` and `ops`)")
    inputs = data.get("inputs")
    ops = data.get("ops", list(DEFAULT_OPS))
    if inputs is not None and not (isinstance(inputs, list) and all(isinstance(s, str) for s in inputs)):
        raise FeatureSpecError(f"{path}: `inputs` must be a list of strings")
    if not (isinstance(ops, list) and all(isinstance(s, str) for s in ops)):
        raise FeatureSpecError(f"{path}: `ops` must be a list of strings")
    bad = [op for op in ops if op not in ALL_OPS]
    if bad:
        raise FeatureSpecError(f"{path}: unknown operators {', '.join(bad)}; known: {' '.join(ALL_OPS)}")
    for name in inputs or []:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?", name):
            raise FeatureSpecError(f"{path}: {name!r} is not an input name or `name[i]`")
    return FeatureSpec(tuple(inputs) if inputs is not None else None, tuple(ops))


@dataclass(frozen=True)
class RobotFrame:
    """World-frame demonstrations (pips' `bot_pose`, `bot_theta`): the inputs holding the robot's own
    position and heading. Features then read every other position relative to the robot and every vector
    in the robot's frame (ahead, left, bearing), never a world coordinate: where in the building an episode
    took place must not decide what the robot does."""

    position: str  # vec input, the robot's position in the world
    heading: str  # num input, its heading in radians


@dataclass(frozen=True, eq=False)
class SlotGuard:
    """When a sensor slot holds a reading: `expr` (bool) holds, `values` over the examples. Features of the
    guarded input elements are undefined (NaN) elsewhere, so no threshold is ever fitted to what an empty
    slot stores (pips' far-away sentinel, socnav's (100, 0) m); a learned atom is written `expr && atom`,
    which the interpreter decides as the search did (NaN compares false)."""

    roots: frozenset[tuple[str, int | None]]  # (input, element) pairs the guard covers
    expr: ir.Expr
    values: BoolArray


@dataclass(frozen=True, eq=False)
class BoolAtom:
    """A bool input or its negation, usable as an atom as it stands."""

    expr: ir.Expr
    values: BoolArray


@dataclass(frozen=True, eq=False)
class FeatureSet:
    """Numeric features (IR, values over the examples as rows of `values`, depth) and bool atoms."""

    examples: Examples
    exprs: tuple[ir.Expr, ...]
    values: FloatArray  # shape (len(exprs), len(examples)); the interpreter's exact values
    depths: tuple[int, ...]
    bools: tuple[BoolAtom, ...]
    enumerated: int  # numeric candidates built before pruning
    pruned: int  # dropped as constant or equivalent to an earlier feature
    slot_guards: tuple[SlotGuard, ...] = ()
    guards: tuple[frozenset[int], ...] = ()  # per feature, the slot_guards (indices) it needs; may be empty
    frame: RobotFrame | None = None

    def __len__(self) -> int:
        return len(self.exprs)

    def guard_of(self, expr: ir.Expr) -> ir.Expr | None:
        """The condition under which feature `expr` is defined (`g1 && g2`), or None when it always is."""
        if not self.guards:
            return None
        try:
            k = self.exprs.index(expr)
        except ValueError:
            return None
        out: ir.Expr | None = None
        for g in sorted(self.guards[k]):
            e = self.slot_guards[g].expr
            out = e if out is None else ir.Logic("&&", out, e, ir.BOOL)
        return out


@dataclass(frozen=True, eq=False)
class _Node:
    expr: ir.Expr
    values: FloatArray  # (n,) for num, (n, 2) for vec
    cost: int
    idx: int  # position in its pool: the enumeration order
    guards: frozenset[int] = frozenset()  # the slot guards the value depends on (NaN where one fails)


def _canon_nan(v: FloatArray) -> FloatArray:
    return np.where(np.isnan(v), np.nan, v + 0.0)  # one NaN pattern, and -0.0 → 0.0


def _rank_keys(v: FloatArray) -> tuple[bytes, bytes] | None:
    """Keys of the value order on the examples (and of its reverse); None for a constant feature.

    Two features with the same order (ties included, NaN apart since it compares false) admit exactly the
    same threshold partitions `f < θ` / `f > θ`, and f and −f too with the comparison turned round, so
    keeping the first of them loses no predicate the search could find.
    """
    order = np.argsort(v)  # NaN last; the order among equal values does not matter for dense ranks
    sv = v[order]
    valid = int(np.count_nonzero(~np.isnan(sv)))
    if valid == 0 or sv[0] == sv[valid - 1]:
        return None
    step = np.empty(len(v), dtype=np.int32)
    step[0] = 0
    step[1:] = sv[1:] != sv[:-1]
    dense = np.cumsum(step, dtype=np.int32)
    top = int(dense[valid - 1])
    dense[valid:] = -1
    fwd = np.empty(len(v), dtype=np.int32)
    fwd[order] = dense
    rev = np.where(fwd < 0, -1, top - fwd).astype(np.int32)
    return (hashlib.blake2b(fwd.tobytes(), digest_size=16).digest(),
            hashlib.blake2b(rev.tobytes(), digest_size=16).digest())


def _wrap(d: FloatArray) -> FloatArray:
    # idipsc.prims.wrap_angle, elementwise, with the same operations in the same order.
    out = d - TWO_PI * np.ceil((d - math.pi) / TWO_PI)
    return np.where(np.isfinite(d), out, np.nan)


class _Builder:
    def __init__(self, examples: Examples, depth: int, spec: FeatureSpec, frame: RobotFrame | None = None,
                 guards: tuple[SlotGuard, ...] = ()) -> None:
        self.ex = examples
        self.depth = depth
        self.ops = frozenset(spec.ops)
        self.spec = spec
        self.frame = frame
        self.slot_guards = guards
        self.heading: ir.Expr | None = None  # vec(cos(heading), sin(heading)) under a frame
        self.bearing_zero: ir.Expr | None = None  # the heading as an angle: bearings are measured from it
        if frame is not None:
            theta = ir.InputRef(frame.heading, None, ir.Type("num", _input_dim(examples, frame.heading)))
            unit = ir.Type("num", DIMENSIONLESS)
            self.heading = ir.MakeVec(ir.Prim("cos", (theta,), unit), ir.Prim("sin", (theta,), unit),
                                      ir.Type("vec", DIMENSIONLESS))
            # pips has no angle dimension: its heading, a plain number, is read in radians
            self.bearing_zero = theta if theta.type.dim == ANGLE else ir.Arith(
                "*", theta, ir.Const(1.0, ir.Type("num", ANGLE)), ir.Type("num", ANGLE))
        self.nums: list[_Node] = []  # kept numeric features in enumeration order
        self.vecs: list[_Node] = []  # vectors (inputs and vector arithmetic of inputs)
        self.seen: set[bytes] = set()
        self.exact_seen: set[bytes] = set()
        self.vec_seen: set[bytes] = set()
        self.enumerated = 0
        self.pruned = 0

    def add_num(self, expr: ir.Expr, values: FloatArray, cost: int, guards: frozenset[int] = frozenset()
                ) -> None:
        self.enumerated += 1
        exact = hashlib.blake2b(_canon_nan(values).tobytes(), digest_size=16).digest()
        if exact in self.exact_seen:  # the same values again: no need to sort them
            self.pruned += 1
            return
        self.exact_seen.add(exact)
        keys = _rank_keys(values)
        if keys is None or keys[0] in self.seen or keys[1] in self.seen:
            self.pruned += 1
            return
        self.seen.add(keys[0])
        self.nums.append(_Node(expr, values, cost, len(self.nums), guards))

    def add_vec(self, expr: ir.Expr, values: FloatArray, cost: int, guards: frozenset[int] = frozenset()
                ) -> None:
        key = hashlib.blake2b(_canon_nan(values).tobytes(), digest_size=16).digest()
        if key in self.vec_seen or bool(np.all(values == values[:1])):
            return
        self.vec_seen.add(key)
        self.vecs.append(_Node(expr, values, cost, len(self.vecs), guards))
        comp_type = ir.Type("num", expr.type.dim)
        axes: tuple[tuple[Literal[0, 1], str], ...] = ((0, "x"), (1, "y"))
        for axis, op in axes:
            if op not in self.ops:
                continue
            if self.heading is None:
                self.add_num(ir.Component(expr, axis, comp_type), np.ascontiguousarray(values[:, axis]), cost,
                             guards)
            else:
                comp = self.robot_axis(expr, axis)
                self.add_num(comp, self.undefined(self.eval(comp), guards), cost, guards)

    def robot_axis(self, v: ir.Expr, axis: Literal[0, 1]) -> ir.Expr:
        """v ahead of the robot (`dot(v, h)`) or to its left (`cross(h, v)`), h its heading as a unit vector."""
        assert self.heading is not None
        t = ir.Type("num", v.type.dim)
        return ir.Prim("dot", (v, self.heading), t) if axis == 0 else ir.Prim("cross", (self.heading, v), t)

    def eval(self, expr: ir.Expr) -> FloatArray:
        """Values through the shared vectorized evaluator: thresholds must decide as the interpreter does."""
        return np.asarray(vector.eval_expr(expr, self.ex), dtype=np.float64)

    def undefined(self, values: FloatArray, guards: frozenset[int]) -> FloatArray:
        """`values` with NaN wherever one of the slot guards fails (an empty slot has no reading)."""
        if not guards:
            return np.ascontiguousarray(values)
        ok = np.logical_and.reduce([self.slot_guards[g].values for g in guards])
        out = np.array(values, dtype=np.float64)
        out[~ok] = np.nan
        return out

    def guards_of(self, name: str, index: int | None) -> frozenset[int]:
        return frozenset(k for k, g in enumerate(self.slot_guards) if (name, index) in g.roots)

    def leaves(self) -> tuple[list[tuple[ir.Expr, FloatArray, frozenset[int]]], list[BoolAtom]]:
        vec_leaves: list[tuple[ir.Expr, FloatArray, frozenset[int]]] = []
        bools: list[BoolAtom] = []
        frame = self.frame
        own = frame.position if frame is not None else None
        for spec in self.ex.domain.inputs:
            if frame is not None and spec.name in (frame.position, frame.heading):
                continue  # the robot's own world pose: only what other things are relative to it
            for index in _indices(spec):
                if not self.spec.allows_input(spec.name, index):
                    continue
                col = self.ex.inputs[spec.name]
                raw = col if index is None else col[:, index]
                ref = ir.InputRef(spec.name, index, ir.Type(spec.kind, spec.dim))
                guards = self.guards_of(spec.name, index)
                if spec.kind == "bool":
                    vals = np.asarray(raw, dtype=np.bool_)
                    if vals.all() or not vals.any():
                        continue  # constant on the examples: an atom that decides nothing
                    bools.append(BoolAtom(ref, vals))
                    bools.append(BoolAtom(ir.Not(ref), ~vals))
                elif spec.kind == "vec" and own is not None and spec.dim == _input_dim(self.ex, own):
                    # a position in the world: where it is from the robot
                    rel = ir.Arith("-", ref, ir.InputRef(own, None, ref.type), ref.type)
                    vec_leaves.append((rel, self.eval(rel), guards))
                elif spec.kind == "vec":
                    vec_leaves.append((ref, np.asarray(raw, dtype=np.float64), guards))
                else:
                    self.add_num(ref, self.undefined(np.asarray(raw, dtype=np.float64), guards), 0, guards)
        return vec_leaves, bools

    def run(self) -> tuple[list[_Node], list[BoolAtom]]:
        with np.errstate(all="ignore"):
            vec_leaves, bools = self.leaves()
            for expr, vals, guards in vec_leaves:
                self.add_vec(expr, self.undefined_vec(vals, guards), 0, guards)
            leaf_vecs = list(self.vecs)
            if self.depth >= 1:
                self.vector_arith(leaf_vecs)
            for level in range(1, self.depth + 1):
                self.level(level, leaf_vecs)
        return self.nums, bools

    def undefined_vec(self, values: FloatArray, guards: frozenset[int]) -> FloatArray:
        if not guards:
            return values
        return np.stack([self.undefined(values[:, 0], guards), self.undefined(values[:, 1], guards)], axis=1)

    def vector_arith(self, leaf_vecs: list[_Node]) -> None:
        # Vector results are built from input vectors only (cost 1): deeper vector sums and differences
        # multiply the feature count without adding quantities a hallway policy thresholds on.
        for i, a in enumerate(leaf_vecs):
            for j, b in enumerate(leaf_vecs):
                if i == j or a.expr.type.dim != b.expr.type.dim:
                    continue
                t = a.expr.type
                guards = a.guards | b.guards
                if "v-" in self.ops:
                    diff = self.relative_difference(a.expr, b.expr)
                    self.add_vec(diff, self.undefined_vec(self.vec_values(diff, a.values - b.values), guards),
                                 1, guards)
                # a sum of two positions relative to the robot is no place at all
                if "v+" in self.ops and i < j and not (self.is_relative(a.expr) or self.is_relative(b.expr)):
                    self.add_vec(ir.Arith("+", a.expr, b.expr, t), a.values + b.values, 1, guards)
        if "vneg" in self.ops:
            for a in leaf_vecs:
                self.add_vec(ir.Neg(a.expr, a.expr.type), -a.values, 1, a.guards)

    def is_relative(self, e: ir.Expr) -> bool:
        return (self.frame is not None and isinstance(e, ir.Arith) and isinstance(e.right, ir.InputRef)
                and e.right.name == self.frame.position)

    def relative_difference(self, a: ir.Expr, b: ir.Expr) -> ir.Expr:
        """a − b; of two positions relative to the robot, the difference of the positions themselves."""
        if self.is_relative(a) and self.is_relative(b):
            assert isinstance(a, ir.Arith) and isinstance(b, ir.Arith)
            return ir.Arith("-", a.left, b.left, a.type)
        return ir.Arith("-", a, b, a.type)

    def vec_values(self, e: ir.Expr, fallback: FloatArray) -> FloatArray:
        return fallback if self.frame is None else np.asarray(vector.eval_expr(e, self.ex), dtype=np.float64)

    def level(self, cost: int, leaf_vecs: list[_Node]) -> None:
        """Every feature of exactly `cost` operators (components are free), in a fixed order."""
        vecs = [v for v in self.vecs if v.cost == cost - 1]
        for v in vecs:
            self.vec_unary(v, cost)
        for a in self.vecs:
            for b in self.vecs:
                if a.cost + b.cost + 1 == cost:
                    self.vec_binary(a, b, cost)
        nums = list(self.nums)
        for a in nums:
            if a.cost == cost - 1:
                self.num_unary(a, cost)
        # Binary scalar operators need an angle pair (angle_diff) or a scalar input on one side, so only
        # those pairs are visited (all pairs of thousands of features would be millions of checks).
        angles = [a for a in nums if a.expr.type.dim == ANGLE]
        scalars = [a for a in nums if _is_scalar_input(a.expr)]
        pairs: dict[tuple[int, int], tuple[_Node, _Node]] = {}
        for group_a, group_b in ((angles, angles), (scalars, nums), (nums, scalars)):
            for a in group_a:
                for b in group_b:
                    if a.cost + b.cost + 1 == cost:
                        pairs.setdefault((a.idx, b.idx), (a, b))
        for key in sorted(pairs):
            self.num_binary(*pairs[key], cost)

    def vec_unary(self, v: _Node, cost: int) -> None:
        x, y = v.values[:, 0], v.values[:, 1]
        if "norm" in self.ops:
            norm = _prim("norm", v.expr, dim=v.expr.type.dim)
            self.add_num(norm, np.sqrt(x * x + y * y) if self.frame is None else
                         self.undefined(self.eval(norm), v.guards), cost, v.guards)
        # The angle of a zero vector is atan2(±0, ±0): 0 or ±π by the signs of zero alone (pips learned
        # `Angle(front_v) > 3.0874` from that), so a vector that is exactly zero anywhere gets no angle.
        if "angle" in self.ops and not bool(((x == 0.0) & (y == 0.0)).any()):
            # atan2 through the shared vectorized evaluator: numpy's own may use SIMD code that differs
            # from libm in the last bit, and thresholds must decide as the interpreter does. Under a robot
            # frame the angle is the bearing from the robot's heading.
            expr: ir.Expr = _prim("angle", v.expr, dim=ANGLE)
            if self.bearing_zero is not None:
                expr = _prim("angle_diff", expr, self.bearing_zero, dim=ANGLE)
            self.add_num(expr, self.undefined(self.eval(expr), v.guards), cost, v.guards)

    def vec_binary(self, a: _Node, b: _Node, cost: int) -> None:
        ax, ay, bx, by = a.values[:, 0], a.values[:, 1], b.values[:, 0], b.values[:, 1]
        da, db = a.expr.type.dim, b.expr.type.dim
        g = a.guards | b.guards
        if "dist" in self.ops and da == db and _order(a, b):
            dx, dy = ax - bx, ay - by
            dist = self.binary_prim("dist", a, b, da)
            self.add_num(dist, self.values_of(dist, np.sqrt(dx * dx + dy * dy), g), cost, g)
        if "dot" in self.ops and _order(a, b, allow_same=True):
            dot = self.binary_prim("dot", a, b, da * db)
            self.add_num(dot, self.values_of(dot, ax * bx + ay * by, g), cost, g)
        if "cross" in self.ops and _order(a, b):
            cross = self.binary_prim("cross", a, b, da * db)
            self.add_num(cross, self.values_of(cross, ax * by - ay * bx, g), cost, g)

    def binary_prim(self, name: str, a: _Node, b: _Node, dim: Dim) -> ir.Expr:
        # the distance between two positions relative to the robot is the distance between the positions
        if name == "dist" and self.is_relative(a.expr) and self.is_relative(b.expr):
            assert isinstance(a.expr, ir.Arith) and isinstance(b.expr, ir.Arith)
            return _prim("dist", a.expr.left, b.expr.left, dim=dim)
        return _prim(name, a.expr, b.expr, dim=dim)

    def values_of(self, e: ir.Expr, fallback: FloatArray, guards: frozenset[int]) -> FloatArray:
        """Without a frame the numpy values (the leaves are inputs as stored); under one, the evaluator's."""
        return fallback if self.frame is None else self.undefined(self.eval(e), guards)

    def num_unary(self, a: _Node, cost: int) -> None:
        if "abs" in self.ops:
            self.add_num(_prim("abs", a.expr, dim=a.expr.type.dim), np.abs(a.values), cost, a.guards)
        if "sq" in self.ops:
            self.add_num(_prim("sq", a.expr, dim=a.expr.type.dim ** 2), a.values * a.values, cost, a.guards)

    def num_binary(self, a: _Node, b: _Node, cost: int) -> None:
        da, db = a.expr.type.dim, b.expr.type.dim
        g = a.guards | b.guards
        if "angle_diff" in self.ops and da == ANGLE and db == ANGLE and _order(a, b):
            self.add_num(_prim("angle_diff", a.expr, b.expr, dim=ANGLE), _wrap(a.values - b.values), cost, g)
        # Scalar arithmetic needs a scalar *input* on one side (pips' door_state, bot_theta): between two
        # derived features it grows quadratically and the vector operators already give differences of
        # components ((a - b).x). A features file listing inputs and `*` still gets exactly this rule.
        if not (_is_scalar_input(a.expr) or _is_scalar_input(b.expr)):
            return
        if da == db and _order(a, b):
            if "+" in self.ops:
                self.add_num(ir.Arith("+", a.expr, b.expr, ir.Type("num", da)), a.values + b.values, cost, g)
            if "-" in self.ops:
                self.add_num(ir.Arith("-", a.expr, b.expr, ir.Type("num", da)), a.values - b.values, cost, g)
        if "*" in self.ops and _order(a, b, allow_same=True):
            self.add_num(ir.Arith("*", a.expr, b.expr, ir.Type("num", da * db)), a.values * b.values, cost, g)
        if "/" in self.ops and a is not b:
            self.add_num(ir.Arith("/", a.expr, b.expr, ir.Type("num", da / db)), a.values / b.values, cost, g)


def _order(a: _Node, b: _Node, *, allow_same: bool = False) -> bool:
    """For symmetric operators: build each unordered pair once (the earlier one on the left)."""
    if a is b:
        return allow_same
    return a.idx < b.idx


def _is_scalar_input(e: ir.Expr) -> bool:
    return isinstance(e, ir.InputRef) and e.type.kind == "num"


def _prim(name: str, *args: ir.Expr, dim: Dim) -> ir.Prim:
    return ir.Prim(name, tuple(args), ir.Type("num", dim))


def _indices(spec: InputSpec) -> list[int | None]:
    return [None] if spec.size is None else list(range(spec.size))


def _input_dim(examples: Examples, name: str) -> Dim:
    spec = examples.domain.input(name)
    assert spec is not None
    return spec.dim


def build_features(examples: Examples, *, depth: int = 2, restrict: FeatureSpec | None = None,
                   frame: RobotFrame | None = None, guards: tuple[SlotGuard, ...] = ()) -> FeatureSet:
    """All pruned numeric features of up to `depth` operators (components free) and the bool atoms.

    With `frame` (world-frame demonstrations), positions are read relative to the robot and vectors in
    its frame; with `guards`, a feature of a guarded slot is NaN where the slot is empty."""
    if depth < 0:
        raise ValueError("feature depth must be at least 0")
    spec = restrict or FeatureSpec()
    _check_spec(examples, spec)
    if frame is not None:
        _check_frame(examples, frame)
    builder = _Builder(examples, depth, spec, frame, guards)
    nodes, bools = builder.run()
    n = len(examples)
    values = np.stack([nd.values for nd in nodes]) if nodes else np.zeros((0, n), dtype=np.float64)
    return FeatureSet(examples, tuple(nd.expr for nd in nodes), np.ascontiguousarray(values),
                      tuple(nd.cost for nd in nodes), tuple(bools), builder.enumerated, builder.pruned,
                      guards, tuple(nd.guards for nd in nodes) if guards else (), frame)


def robot_frame(examples: Examples) -> RobotFrame | None:
    """The robot's pose inputs when the demonstrations are in the world frame (pips' `bot_pose`, `bot_theta`)."""
    from idipsc.demos.pips import robot_pose_inputs

    found = robot_pose_inputs(examples.domain)
    return None if found is None else RobotFrame(*found)


def slot_guards(examples: Examples, frame: RobotFrame | None = None) -> tuple[SlotGuard, ...]:
    """When each sensor slot holds a reading, for the inputs that have empty slots:

    - an array input `NAME_present[N]` (socnav's `human_present`) guards element i of every array input of
      the same size and prefix (`human_pos[i]`, `human_vel[i]`);
    - a position that is ever farther than pips' sentinel distance (demos.pips.ABSENT_BEYOND; from the
      robot under a frame) is guarded by `norm(p) < 1000 m` (`norm(p - robot) < …`), and so is the velocity
      recorded with it.
    """
    from idipsc.demos.pips import ABSENT_BEYOND, velocity_of

    domain = examples.domain
    out: list[SlotGuard] = []
    for spec in domain.inputs:
        if spec.kind != "bool" or spec.size is None or not spec.name.endswith("present"):
            continue
        prefix = spec.name[: -len("present")]
        guarded = [s.name for s in domain.inputs if s is not spec and s.size == spec.size and prefix
                   and s.name.startswith(prefix)]
        for i in range(spec.size):
            ref = ir.InputRef(spec.name, i, ir.BOOL)
            vals = np.asarray(examples.inputs[spec.name][:, i], dtype=np.bool_)
            if guarded and not vals.all():
                out.append(SlotGuard(frozenset((g, i) for g in guarded), ref, vals))
    for spec in domain.inputs:
        if spec.kind != "vec" or spec.size is not None or (frame is not None and spec.name == frame.position):
            continue
        ref = ir.InputRef(spec.name, None, ir.Type("vec", spec.dim))
        rel: ir.Expr = ref if frame is None else ir.Arith("-", ref, ir.InputRef(frame.position, None, ref.type),
                                                          ref.type)
        limit = ir.Const(ABSENT_BEYOND, ir.Type("num", spec.dim))
        cond = ir.Compare("<", ir.Prim("norm", (rel,), ir.Type("num", spec.dim)), limit, ir.BOOL)
        vals = np.asarray(vector.eval_expr(cond, examples), dtype=np.bool_)
        if vals.all():
            continue  # always a reading
        roots = {(spec.name, None)}
        vel = velocity_of(domain, spec.name)
        if vel is not None:
            roots.add((vel, None))
        out.append(SlotGuard(frozenset(roots), cond, vals))
    return tuple(out)


def _check_frame(examples: Examples, frame: RobotFrame) -> None:
    pos, heading = examples.domain.input(frame.position), examples.domain.input(frame.heading)
    if pos is None or pos.kind != "vec" or pos.size is not None:
        raise FeatureSpecError(f"robot frame: {frame.position!r} is not a vec input")
    if heading is None or heading.kind != "num" or heading.size is not None or heading.dim not in (
            DIMENSIONLESS, ANGLE):
        raise FeatureSpecError(f"robot frame: {frame.heading!r} is not a num input in radians")


def _check_spec(examples: Examples, spec: FeatureSpec) -> None:
    if spec.inputs is None:
        return
    names = {s.name: s for s in examples.domain.inputs}
    for item in spec.inputs:
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?", item)
        base = m.group(1) if m else item
        if base not in names:
            raise FeatureSpecError(f"features: {item!r} is not an input of domain {examples.domain.name!r}")
        size = names[base].size
        if m and m.group(2) is not None and (size is None or int(m.group(2)) >= size):
            raise FeatureSpecError(f"features: {item!r} is out of range for input {base!r}")


def evaluate_numeric(expr: ir.Expr, examples: Examples) -> FloatArray:
    """The values of a param-free numeric expression over all examples (the interpreter's, vectorized)."""
    return np.asarray(vector.eval_expr(expr, examples), dtype=np.float64)


__all__ = ["ALL_OPS", "DEFAULT_OPS", "BoolAtom", "FeatureSet", "FeatureSpec", "FeatureSpecError", "RobotFrame",
           "SlotGuard", "build_features", "evaluate_numeric", "load_feature_spec", "robot_frame", "slot_guards"]
