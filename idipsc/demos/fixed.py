"""Fixed-layout JSON messages: ordinary JSON with every field at a fixed offset, decoded in bulk by numpy."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from idipsc.demos.examples import Examples
from idipsc.demos.validate import Array, Columns
from idipsc.domain import Domain

# Parsing decimal text one value at a time costs ~0.4 µs per number on the project's machines, too slow for a
# million examples of twenty numbers. So the MCAP writer pads every field to a fixed width (JSON allows
# blanks around values): floats as `% .16e` (17 significant digits, exact), ints as `%20d`, strings padded
# after their closing quote, booleans as `true `/`false`. Every canonical message of a file then has the same
# length and the same bytes outside its fields, and the reader checks those bytes and decodes all fields of a
# batch with array arithmetic. Any message that does not match exactly goes through `json.loads`. The
# writer builds the same bytes as byte matrices too (`encode`), leaving Python only the numbers it is not
# sure of; `encode_python` is the one-`%`-per-message reference the tests hold it to.

U8 = npt.NDArray[np.uint8]
U64 = npt.NDArray[np.uint64]
T = TypeVar("T")
IntArray = npt.NDArray[np.int64]
BoolMask = npt.NDArray[np.bool_]

FLOAT_W = 23  # `% .16e` with a two-digit exponent: sign, d, '.', 16 digits, 'e', sign, 2 digits
INT_W = 20
BOOL_W = 5
_TRUE = np.frombuffer(b"true ", dtype=np.uint8)
_FALSE = np.frombuffer(b"false", dtype=np.uint8)

# Extended precision (x87: a 64-bit significand) holds every 17-digit mantissa and 10**k for k <= 27 exactly,
# so one multiplication or division rounds once; rounding that again to double is wrong only when the
# first result lies exactly half-way between two doubles (its 11 dropped bits are 10000000000), which is
# detected and sent to numpy's own parser.
_P10 = np.ones(28, dtype=np.longdouble)
for _k in range(1, 28):
    _P10[_k] = _P10[_k - 1] * np.longdouble(10)


def _x87_ok() -> bool:
    info = np.finfo(np.longdouble)
    if info.nmant != 63 or np.dtype(np.longdouble).itemsize != 16 or np.little_endian is False:
        return False
    tie = np.array([1], dtype=np.longdouble) + np.longdouble(2) ** -53  # half-way between 1 and 1 + 2**-52
    return (int(tie.view(np.uint64)[0]) & 0x7FF) == 0x400  # int(): numpy 1.x has no uint64 & int


_EXACT_LD = _x87_ok()
_FLOAT_SKELETON = "  ." + " " * 16 + "e   "
_FLOAT_VARIABLE = [0, 1, *range(3, 19), 20, 21, 22]
_D_ADD = np.uint64(0x4646464646464646)
_D_SUB = np.uint64(0x3030303030303030)
_HIGH = np.uint64(0x8080808080808080)


@dataclass(frozen=True)
class Field:
    offset: int
    width: int
    kind: str  # "int", "float", "bool", "act", "src"
    target: str  # an input name, or "#t", "#episode", ... for the message keys (never an identifier)
    element: int = 0  # the flat index within the input's value

    def variable(self) -> range | list[int]:
        """Offsets (within the field) of the bytes that vary; a float's '.' and 'e' are fixed."""
        return _FLOAT_VARIABLE if self.kind == "float" else range(self.width)


@dataclass(frozen=True)
class Layout:
    """Where every field of a canonical message of one domain sits; `aw`/`sw` are the string widths."""

    domain: Domain
    aw: int
    sw: int
    fields: tuple[Field, ...]
    skeleton: bytes  # the message with every field blanked
    fmt: str  # the %-format that writes a message from its field values in order
    cache: dict[str, object] = field(default_factory=dict, compare=False, hash=False, repr=False)

    @property
    def length(self) -> int:
        return len(self.skeleton)


def make_layout(domain: Domain, aw: int, sw: int) -> Layout:
    pieces: list[str] = []
    fields: list[Field] = []
    fmt: list[str] = []
    pos = 0

    def lit(text: str) -> None:
        nonlocal pos
        pieces.append(text)
        fmt.append(text.replace("%", "%%"))
        pos += len(text)

    def fld(kind: str, target: str, element: int = 0) -> None:
        nonlocal pos
        if kind == "float":  # blanks before the value put its 16 fraction digits on an 8-byte boundary
            lit(" " * ((-(pos + 3)) % 8))
        width = {"int": INT_W, "float": FLOAT_W, "bool": BOOL_W, "act": aw, "src": sw}[kind]
        fields.append(Field(pos, width, kind, target, element))
        pieces.append(_FLOAT_SKELETON if kind == "float" else " " * width)
        fmt.append({"int": "%20d", "float": "% .16e"}.get(kind, "%s"))
        pos += width

    lit('{"episode":')
    fld("int", "#episode")
    lit(',"t":')
    fld("float", "#t")
    lit(',"prev":')
    fld("act", "#prev")
    lit(',"next":')
    fld("act", "#next")
    lit(',"state":{')
    for k, spec in enumerate(domain.inputs):
        lit(("," if k else "") + json.dumps(spec.name) + ":")
        kind = "bool" if spec.kind == "bool" else "float"
        per = 2 if spec.kind == "vec" else 1
        count = spec.size if spec.size is not None else 1
        if spec.size is not None:
            lit("[")
        for j in range(count):
            if j:
                lit(",")
            if per == 2:
                lit("[")
                fld(kind, spec.name, 2 * j)
                lit(",")
                fld(kind, spec.name, 2 * j + 1)
                lit("]")
            else:
                fld(kind, spec.name, j)
        if spec.size is not None:
            lit("]")
    lit('},"weight":')
    fld("float", "#weight")
    lit(',"source":')
    fld("src", "#source")
    lit("}")
    lit(" " * ((-pos) % 8))  # a whole number of 8-byte words, so that rows can be viewed as words
    return Layout(domain, aw, sw, tuple(fields), "".join(pieces).encode("ascii"), "".join(fmt))


def quoted(text: str, width: int) -> str:
    return json.dumps(text, ensure_ascii=True).ljust(width)


def widths(examples: Examples) -> tuple[int, int]:
    """The string widths a file's layout needs: the longest quoted action name and source."""
    aw = max(len(json.dumps(a, ensure_ascii=True)) for a in examples.domain.actions)
    sw = max((len(json.dumps(s, ensure_ascii=True)) for s in set(examples.source)), default=2)
    return aw, sw


def plain_message(ex: Examples, i: int) -> bytes:
    """Example i as ordinary compact JSON (for examples with extra keys or huge exponents)."""
    body: dict[str, object] = {
        "episode": int(ex.episode[i]), "t": float(ex.t[i]),
        "prev": ex.domain.actions[ex.prev[i]], "next": ex.domain.actions[ex.next[i]],
        "state": ex.state(i), "weight": float(ex.weight[i]), "source": ex.source[i],
    }
    if ex.extra and ex.extra[i]:
        body.update({k: v for k, v in ex.extra[i].items() if k not in body})
    return json.dumps(body, separators=(",", ":"), ensure_ascii=True, allow_nan=False).encode("ascii")


def encode_python(ex: Examples, layout: Layout) -> list[bytes]:
    """Messages formatted by Python, one `%` per message: the reference `encode` must equal (tests)."""
    n = len(ex)
    acts = [quoted(a, layout.aw) for a in ex.domain.actions]
    cols: list[Sequence[object]] = []
    flat = {s.name: ex.inputs[s.name].reshape(n, int(np.prod(s.shape))) for s in ex.domain.inputs}
    for f in layout.fields:
        if f.target == "#episode":
            cols.append(ex.episode.tolist())
        elif f.target in ("#t", "#weight"):
            cols.append((ex.t if f.target == "#t" else ex.weight).tolist())
        elif f.target in ("#prev", "#next"):
            cols.append([acts[i] for i in (ex.prev if f.target == "#prev" else ex.next).tolist()])
        elif f.target == "#source":
            cache = {s: quoted(s, layout.sw) for s in set(ex.source)}
            cols.append([cache[s] for s in ex.source])
        elif f.kind == "bool":
            cols.append(["true " if b else "false" for b in flat[f.target][:, f.element].tolist()])
        else:
            cols.append(flat[f.target][:, f.element].tolist())
    fmt, length = layout.fmt, layout.length
    out: list[bytes] = []
    for i, row in enumerate(zip(*cols, strict=True)):
        msg = (fmt % row).encode("ascii")
        if len(msg) != length or (ex.extra and ex.extra[i]):  # a three-digit exponent, or extra keys
            msg = plain_message(ex, i)
        out.append(msg)
    return out


_EXACT_P10 = np.array([10.0**k for k in range(23)])  # the powers of ten that doubles hold exactly


def _ascii8(a: IntArray) -> U64:
    """Numbers below 10**8 as words of eight ASCII digits (the first digit in the lowest byte): the digit
    split is done on lanes of the word, two four-digit lanes, then four pairs, then eight digits."""
    v = a.astype(np.uint64)
    hi = v // np.uint64(10000)
    v = hi | ((v - hi * np.uint64(10000)) << _S32)
    t = ((v * np.uint64(10486)) >> np.uint64(20)) & np.uint64(0x0000007F0000007F)  # lane // 100
    v = t | ((v - t * _HUNDRED) << _S16)
    t = ((v * np.uint64(103)) >> np.uint64(10)) & np.uint64(0x000F000F000F000F)  # lane // 10 (< 100)
    v = t | ((v - t * _TEN) << _S8)
    v += _D_SUB
    return v


def format_into(R: U8, offsets: IntArray, x: npt.NDArray[np.float64]) -> BoolMask:
    """Write `% .16e` of x[:, j] into the float field at offsets[j] of every row of R (whose skeleton
    holds the '.' and 'e'); say where that is certain. The rest is left to Python.

    The 17 significant digits are round(|x| * 10**(16 - e)), computed in extended precision with one
    rounding: that is the correctly rounded value unless the product lies within twice its own rounding
    error of a half-integer; those (about 1.5%), three-digit exponents and values outside 10**±27 are
    left to Python. What is written is checked by parsing it back.
    """
    ok = np.zeros(x.shape, dtype=np.bool_)
    if not _EXACT_LD or x.size == 0:
        return ok
    a = np.abs(x)
    zero = a == 0
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(np.where(zero, 1.0, a))).astype(np.int64)
    k = 16 - e
    ok = np.isfinite(a) & (np.abs(k) <= 27) & (np.abs(e) <= 98)
    kk = np.where(ok, k, 0)
    p = _P10[np.abs(kk)]
    al = a.astype(np.longdouble)
    s = al * p if (kk >= 0).all() else np.where(kk >= 0, al * p, al / p)
    r = np.rint(s)
    # Farther from a tie than twice the product's own rounding error (< 2**-8 below 10**17) ...
    ok &= np.abs(s - r) < np.longdouble(0.5 - 2.0**-7)
    # ... and from 10**16: log10 says 1e-06 is 10**-6 where the double is 9.9999999999999995e-07.
    ok &= (s > np.longdouble(1e16) + np.longdouble(2.0**-6)) | np.isin(a, _EXACT_P10)
    m = np.where(ok, r, 0).astype(np.int64)
    up = m == 10**17  # 9.99...95 rounds up to the next power of ten
    m[up] = 10**16
    e += up
    ok &= zero | ((m >= 10**16) & (m < 10**17))
    m[zero] = 0
    e[zero] = 0
    W = R.view("<u8")
    wi = (offsets + 3) // 8
    W[:, wi] = _ascii8(m // 10**8 % 10**8)
    W[:, wi + 1] = _ascii8(m % 10**8)
    R[:, offsets] = np.where(np.signbit(x), 45, 32)
    R[:, offsets + 1] = m // 10**16 + 48
    R[:, offsets + 20] = np.where(e < 0, 45, 43)
    ae = np.abs(e)
    R[:, offsets + 21] = ae // 10 + 48
    R[:, offsets + 22] = ae % 10 + 48
    back, parsed = parse_floats(R, W, offsets)
    ok &= parsed & (back.view(np.uint64) == x.view(np.uint64))  # bit for bit, -0.0 included
    return ok


def format_floats(x: npt.NDArray[np.float64]) -> tuple[U8, BoolMask]:
    """`format_into` on bare values: their fields (m, 23), one per value (for tests)."""
    R = np.full((x.size, 32), 32, dtype=np.uint8)
    R[:, 7], R[:, 24] = 46, 101  # the skeleton's '.' and 'e' of a field at offset 5
    ok = format_into(R, np.array([5]), x.reshape(-1, 1))
    return R[:, 5:5 + FLOAT_W].copy(), ok[:, 0]


def _runs_of(values: Sequence[T]) -> tuple[list[T], IntArray]:
    """Run heads of a column (as `_runs`) and each row's run number."""
    heads: list[T] = []
    run = np.zeros(len(values), dtype=np.int64)
    last: object = object()
    for i, v in enumerate(values):
        if i == 0 or v != last:
            heads.append(v)
            last = v
        run[i] = len(heads) - 1
    return heads, run


_ENCODE_BATCH = 4096  # rows per pass: the temporaries stay small (fresh memory is slow to fault in)


def encode(ex: Examples, layout: Layout) -> list[bytes]:
    """Every example as a message body: canonical fixed layout where it fits, plain JSON otherwise.

    The canonical messages are assembled as byte matrices (Python's `%` costs ~1 µs a number); the
    few numbers the array path is not sure of are formatted by Python, so the bytes are the same.
    """
    return list(iter_encode(ex, layout))


def iter_encode(ex: Examples, layout: Layout) -> Iterator[bytes]:
    """`encode`, a batch at a time (a writer then never holds every message at once)."""
    for lo in range(0, len(ex), _ENCODE_BATCH):
        yield from _encode_batch(ex.subset(np.arange(lo, min(len(ex), lo + _ENCODE_BATCH))), layout)


def _encode_batch(ex: Examples, layout: Layout) -> list[bytes]:
    n, length = len(ex), layout.length
    plan = _plan(layout)
    R = np.broadcast_to(np.frombuffer(layout.skeleton, dtype=np.uint8), (n, length)).copy()
    plain = np.array([bool(e) for e in ex.extra], dtype=np.bool_) if ex.extra else np.zeros(n, dtype=np.bool_)
    floats = {s.name: ex.inputs[s.name].reshape(n, -1) for s in ex.domain.inputs if s.kind != "bool"}
    floats["#t"], floats["#weight"] = ex.t[:, None], ex.weight[:, None]
    values = np.empty((n, len(plan.floats)), dtype=np.float64)
    for target, (kind, first, count) in plan.columns.items():
        if kind == "float":
            values[:, first:first + count] = floats[target]
    fok = format_into(R, plan.floats, values)
    rows, cols = np.nonzero(~fok)  # ~1.5% of the numbers: Python says what they are
    if len(rows):
        texts = [f"{v: .16e}" for v in values[rows, cols].tolist()]
        fits = np.array([len(t) == FLOAT_W for t in texts], dtype=np.bool_)
        if fits.any():
            joined = "".join(t for t, f in zip(texts, fits.tolist(), strict=True) if f).encode("ascii")
            where = plan.floats[cols[fits]][:, None] + np.arange(FLOAT_W)
            R[rows[fits][:, None], where] = np.frombuffer(joined, dtype=np.uint8).reshape(-1, FLOAT_W)
        plain[rows[~fits]] = True  # a three-digit exponent: that message is written as plain JSON
    if len(plan.bools):
        b = np.concatenate([ex.inputs[s.name].reshape(n, -1) for s in ex.domain.inputs if s.kind == "bool"],
                           axis=1)
        R[:, plan.bools[:, None] + np.arange(BOOL_W)] = np.where(b[..., None], _TRUE, _FALSE)
    acts = [quoted(a, layout.aw) for a in ex.domain.actions]
    for target, texts, index in (("#episode", *_episode_texts(ex)), ("#prev", acts, ex.prev),
                                 ("#next", acts, ex.next), ("#source", *_source_texts(ex, layout.sw))):
        f = plan.by_target[target]
        table = np.frombuffer("".join(texts).encode("ascii"), dtype=np.uint8).reshape(len(texts), f.width)
        R[:, f.offset:f.offset + f.width] = table[index]
    buf = R.tobytes()
    out = [buf[i * length:(i + 1) * length] for i in range(n)]
    for i in np.flatnonzero(plain).tolist():
        out[i] = plain_message(ex, i)
    return out


def _episode_texts(ex: Examples) -> tuple[list[str], IntArray]:
    heads, run = _runs_of(ex.episode.tolist())
    return ["%20d" % h for h in heads], run  # noqa: UP031  (the layout's own format)


def _source_texts(ex: Examples, sw: int) -> tuple[list[str], IntArray]:
    heads, run = _runs_of(ex.source)
    return [quoted(h, sw) for h in heads], run


# ---- decoding -------------------------------------------------------------------------------------

_M1, _M2, _M3 = np.uint64(0x00FF00FF00FF00FF), np.uint64(0x0000FFFF0000FFFF), np.uint64(0xFFFFFFFF)
_S8, _S16, _S32 = np.uint64(8), np.uint64(16), np.uint64(32)
_TEN, _HUNDRED, _TEN_K = np.uint64(10), np.uint64(100), np.uint64(10000)


def _swar8(v: U64, t: U64) -> U64:
    """Eight decimal digits (byte values 0-9, the first in the lowest byte) to their number, in place in
    `v` (`t` is scratch space of the same shape: fewer temporaries, as each costs fresh memory here)."""
    np.right_shift(v, _S8, out=t)
    v *= _TEN
    v += t
    v &= _M1
    np.right_shift(v, _S16, out=t)
    v *= _HUNDRED
    v += t
    v &= _M2
    np.right_shift(v, _S32, out=t)
    v *= _TEN_K
    v += t
    v &= _M3
    return v


def parse_floats(R: U8, W: U64, offsets: IntArray) -> tuple[npt.NDArray[np.float64], BoolMask]:
    """The `% .16e` fields starting at `offsets` of every row: values (n, k), and which have that form.

    `W` is `R` viewed as little-endian words; the layout puts each field's 16 fraction digits in two of
    them, and its '.' and 'e' are checked with the rest of the skeleton.
    """
    wi = (offsets + 3) // 8
    lo, hi = W[:, wi], W[:, wi + 1]  # (n, k) each: the first and last eight fraction digits
    # A byte is a digit iff neither b + 0x46 nor b - 0x30 sets its high bit (carries only add failures).
    bad = lo + _D_ADD
    bad |= hi + _D_ADD
    lo -= _D_SUB
    hi -= _D_SUB
    bad |= lo
    bad |= hi
    bad &= _HIGH
    sign, esign = R[:, offsets], R[:, offsets + 20]
    lead, e1, e2 = R[:, offsets + 1], R[:, offsets + 21], R[:, offsets + 22]
    lead -= np.uint8(48)
    e1 -= np.uint8(48)
    e2 -= np.uint8(48)
    ok = (bad == 0) & (lead <= 9) & (e1 <= 9) & (e2 <= 9)
    ok &= ((sign == 32) | (sign == 45)) & ((esign == 43) | (esign == 45))
    out = np.zeros(ok.shape, dtype=np.float64)
    if not ok.any():
        return out, ok
    mant = _swar8(lo, bad).view(np.int64)
    mant *= 10**8
    mant += _swar8(hi, bad).view(np.int64)
    mant += lead.astype(np.int64) * 10**16
    exp = e1.astype(np.int16)
    exp *= 10
    exp += e2
    np.negative(exp, out=exp, where=esign == 45)
    exp -= 16
    slow = ok.copy()
    if _EXACT_LD:
        fast = ok & (exp >= -27) & (exp <= 27)
        every = bool(fast.all())
        m = (mant if every else mant[fast]).astype(np.longdouble)
        e = exp if every else exp[fast]
        p = _P10[np.abs(e)]
        if (e < 0).all():
            m /= p
        else:
            m = np.where(e >= 0, m * p, m / p)
        y = m.astype(np.float64)
        tie = (np.ascontiguousarray(m).view(np.uint64)[..., ::2] & np.uint64(0x7FF)) == np.uint64(0x400)
        neg = sign == 45
        y = np.where(neg if every else neg[fast], -y, y)
        if every:
            out, slow = y, tie
        else:
            out[fast] = y
            slow[fast] = tie
    if slow.any():  # numpy's own exact (slow) parser for what the fast path cannot settle
        rows, cols = np.nonzero(slow)
        text = R[rows[:, None], offsets[cols][:, None] + np.arange(FLOAT_W)]
        out[rows, cols] = np.ascontiguousarray(text).view(f"S{FLOAT_W}")[:, 0].astype(np.float64)
    return out, ok


def parse_float_fields(F: U8) -> tuple[npt.NDArray[np.float64], BoolMask]:
    """`parse_floats` on bare fields (m, 23), one per row (for tests and single values)."""
    R = np.full((F.shape[0], 32), 32, dtype=np.uint8)
    R[:, 5:5 + FLOAT_W] = F
    vals, ok = parse_floats(R, R.view("<u8"), np.array([5]))
    return vals[:, 0], ok[:, 0]


def parse_bools(F: U8) -> tuple[BoolMask, BoolMask]:
    t = (F == _TRUE).all(axis=-1)
    f = (F == _FALSE).all(axis=-1)
    return t, t | f


_INT = re.compile(rb" *-?(0|[1-9][0-9]{0,17})")


def _runs(F: U8) -> tuple[IntArray, IntArray]:
    """Rows where the field changes from the row before (run heads), and each row's run number.

    Episode, action and source fields change rarely from one example to the next (most examples are
    "stay" examples of the same episode), so each run head is decoded once in Python, not every row.
    """
    change = np.ones(F.shape[0], dtype=np.bool_)
    if F.shape[0] > 1:
        change[1:] = (F[1:] != F[:-1]).any(axis=1)
    return np.flatnonzero(change), np.cumsum(change) - 1


def parse_ints(F: U8) -> tuple[IntArray, BoolMask]:
    """`%20d` fields: blanks, an optional '-', then at most 18 digits without a leading zero."""
    heads, run = _runs(F)
    vals = np.zeros(len(heads), dtype=np.int64)
    good = np.zeros(len(heads), dtype=np.bool_)
    for k, i in enumerate(heads.tolist()):
        text = F[i].tobytes()
        if _INT.fullmatch(text):
            vals[k], good[k] = int(text), True
    return vals[run], good[run]


def _match(F: U8, options: Sequence[bytes]) -> tuple[IntArray, BoolMask]:
    """Which of `options` (padded quoted action names) each field is; -1 for none."""
    heads, run = _runs(F)
    index = {text: k for k, text in enumerate(options)}
    idx = np.array([index.get(F[i].tobytes(), -1) for i in heads.tolist()], dtype=np.int64)
    return idx[run], idx[run] >= 0


def _sources(F: U8) -> tuple[list[str], BoolMask]:
    heads, run = _runs(F)
    texts: list[str] = []
    good = np.ones(len(heads), dtype=np.bool_)
    for k, i in enumerate(heads.tolist()):
        try:
            text = json.loads(F[i].tobytes().rstrip(b" "))
        except (ValueError, RecursionError):
            text = None
        if not isinstance(text, str):
            good[k], text = False, ""
        texts.append(text)
    return [texts[r] for r in run.tolist()], good[run]


@dataclass(frozen=True)
class _Plan:
    """What decoding needs from a layout, as arrays (built once per layout)."""

    template: U64  # the skeleton's words, with the variable bytes zeroed
    mask: U64  # 0xFF on skeleton bytes
    floats: IntArray  # float field offsets, in layout order
    bools: IntArray
    columns: dict[str, tuple[str, int, int]]  # input/t/weight -> ("float"|"bool", first field, count)
    by_target: dict[str, Field]
    actions: list[bytes]


def _plan(layout: Layout) -> _Plan:
    got = layout.cache.get("plan")
    if not isinstance(got, _Plan):
        got = layout.cache["plan"] = _make_plan(layout)
    return got


def _make_plan(layout: Layout) -> _Plan:
    skel = np.frombuffer(layout.skeleton, dtype=np.uint8)
    fixed_bytes = np.ones(layout.length, dtype=np.bool_)
    for f in layout.fields:
        fixed_bytes[f.offset + np.array(list(f.variable()))] = False
    mask = np.where(fixed_bytes, 0xFF, 0).astype(np.uint8)
    fl = [f for f in layout.fields if f.kind == "float"]
    bl = [f for f in layout.fields if f.kind == "bool"]
    columns: dict[str, tuple[str, int, int]] = {}
    for kind, fs in (("float", fl), ("bool", bl)):
        for j, f in enumerate(fs):  # an input's elements are consecutive fields, in element order
            first = columns.get(f.target, (kind, j, 0))
            columns[f.target] = (kind, first[1], first[2] + 1)
    return _Plan(
        template=(skel & mask).view("<u8").copy(), mask=mask.view("<u8").copy(),
        floats=np.array([f.offset for f in fl], dtype=np.int64),
        bools=np.array([f.offset for f in bl], dtype=np.int64), columns=columns,
        by_target={f.target: f for f in layout.fields if f.kind in ("int", "act", "src")},
        actions=[quoted(a, layout.aw).encode("ascii") for a in layout.domain.actions],
    )


def decode(layout: Layout, R: U8) -> tuple[Columns, BoolMask]:
    """Columns of the canonical messages `R` (n, length) and which rows decoded; others need json.loads."""
    n = R.shape[0]
    plan = _plan(layout)
    R = np.ascontiguousarray(R)
    W = R.view("<u8")
    ok = ((W & plan.mask) == plan.template).all(axis=1)
    fv, fok = parse_floats(R, W, plan.floats)
    ok &= fok.all(axis=1)
    bv, bok = parse_bools(R[:, plan.bools[:, None] + np.arange(BOOL_W)])
    ok &= bok.all(axis=1)

    def span(target: str) -> U8:
        f = plan.by_target[target]
        return R[:, f.offset:f.offset + f.width]

    episode, eok = parse_ints(span("#episode"))
    prev, pok = _match(span("#prev"), plan.actions)
    nxt, nok = _match(span("#next"), plan.actions)
    source, sok = _sources(span("#source"))
    ok &= eok & pok & nok & sok

    def column(target: str) -> Array:
        kind, first, count = plan.columns[target]
        if kind == "float":
            return np.ascontiguousarray(fv[:, first:first + count])
        return np.ascontiguousarray(bv[:, first:first + count])

    inputs = {s.name: column(s.name).reshape(n, *s.shape) for s in layout.domain.inputs}
    t, w = fv[:, plan.columns["#t"][1]].copy(), fv[:, plan.columns["#weight"][1]].copy()
    return Columns(inputs, prev, nxt, episode, t, w, source, None), ok
