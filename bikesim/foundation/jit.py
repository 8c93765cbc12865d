"""Compiled kernels for the 1 kHz physics.

A step of the lockstep loop has a few microseconds in all; pure-Python
arithmetic on a handful of floats costs that much by itself. Kernels are
plain functions of floats and float64 arrays (no objects), compiled by numba
on first use and cached on disk, so that a later process loads them in
milliseconds.

numba's own cache checks only the source file of the function it compiled,
not the kernels and constants it calls from other modules, so an edited
dependency would leave a stale kernel in use. bikesim therefore keeps its
kernels in a cache folder named after a hash of the whole package's source:
any change to any module compiles everything afresh.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., object])

PACKAGE = Path(__file__).resolve().parents[1]


def source_hash() -> str:
    """sha256 (first 16 hex digits) of every ``.py`` file of the package, by relative path."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(PACKAGE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_folder() -> Path:
    """Where compiled kernels of this exact source live: under ``$NUMBA_CACHE_DIR`` if set,
    else the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "bikesim", "kernels")
    return Path(root) / source_hash()


# Read by numba when each kernel's cache is set up, so it must be set before the first one.
numba.config.CACHE_DIR = str(cache_folder())  # type: ignore[attr-defined]


def kernel(function: F) -> F:
    """Compile ``function`` in nopython mode with IEEE arithmetic (no fastmath), so a
    kernel computes exactly what the same Python code computes. Kernels keep the GIL:
    they last a microsecond, and handing the GIL to the trial file's fsync thread and
    back would cost ten times that."""
    return cast(F, numba.njit(cache=True)(function))


@kernel
def larger(a: float, b: float) -> float:
    """Python's ``max(a, b)`` of two floats, compiled: ``a`` unless ``b`` is greater, so a
    tie (0.0 against -0.0) keeps the first, as Python does and a compiled ``max`` need not."""
    return b if b > a else a


@kernel
def smaller(a: float, b: float) -> float:
    """Python's ``min(a, b)`` of two floats, compiled: ``a`` unless ``b`` is less."""
    return b if b < a else a
