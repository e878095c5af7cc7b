"""Room for deep expression trees: passes recurse, and 1,000 levels of parentheses must not overflow."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

# Python 3.11 runs pure-Python recursion without growing the C stack, so a higher limit is safe here.
_RECURSION_LIMIT = 20_000


@contextlib.contextmanager
def deep_recursion() -> Iterator[None]:
    old = sys.getrecursionlimit()
    if old >= _RECURSION_LIMIT:
        yield
        return
    sys.setrecursionlimit(_RECURSION_LIMIT)
    try:
        yield
    finally:
        sys.setrecursionlimit(old)
