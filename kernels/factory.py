"""The kernel factories' cache: one build per specialisation, safe to call from the CPU pool's threads.

A factory builds Warp functions and kernels for one set of options; Warp parses their Python source when it
builds them, and CPython 3.11's ``ast`` is not safe when two threads parse at once (``SystemError: AST
constructor recursion depth mismatch``). The optimiser's chunks call factories from the pool's threads, so the
first builds are serialised here; a lookup afterwards only takes an uncontended lock.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")

_BUILDING = threading.RLock()
"""Held while a factory runs (re-entrant: factories call each other)."""


def kernel_factory(build: Callable[P, R]) -> Callable[P, R]:
    """``functools.cache`` of ``build``, with every call under one process-wide re-entrant lock."""
    cached = functools.cache(build)

    @functools.wraps(build)
    def factory(*args: P.args, **kwargs: P.kwargs) -> R:
        with _BUILDING:
            return cached(*args, **kwargs)

    return factory
