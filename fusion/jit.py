"""One switch between the numba-compiled filter and the same code run as plain Python.

`MREC_NO_NUMBA=1` (or numba missing) runs the identical source uninterpreted by numba:
slower, same numbers (tests/fusion/test_fallback.py).

Compiled functions are built without numba's reference-counting runtime (NRT): they allocate
nothing (callers pass every buffer in), so an array view such as `st[0:3]` is a bare pointer
instead of two atomic reference-count operations. With NRT those atomics were half of the
per-sample time of the attitude filter (perf: NRT_incref/NRT_decref). cache=True keeps the
compiled code under fusion/__pycache__ (or NUMBA_CACHE_DIR), in one directory per version of
fusion's sources: the first compile happens once per machine and per change of any fusion module.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

NUMBA_ENABLED = os.environ.get("MREC_NO_NUMBA", "") not in ("1", "true", "yes")

if NUMBA_ENABLED:
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a declared dependency
        NUMBA_ENABLED = False

_SOURCES = Path(__file__).resolve().parent


def cache_dir(sources: Path = _SOURCES) -> str:
    """Where compiled code is kept: a directory named for the content of fusion/*.py.

    numba checks a cached function against its own file only, but the compiled functions inline
    helpers from other modules (the smoother the filter's `predict_tangent`, the filter fusion.heading's
    geometry): a change there alone would load stale machine code. One directory per version of
    all the sources compiles afresh instead (each version's cache is under a megabyte).
    """
    digest = hashlib.sha256()
    for path in sorted(sources.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or str(sources / "__pycache__")
    return os.path.join(base, "numba-" + digest.hexdigest()[:16])


_CACHE_DIR = cache_dir() if NUMBA_ENABLED else ""

# every compiled function (numba dispatcher) made here, for compiled_signatures()
DISPATCHERS: list = []


def compiled_signatures() -> dict[str, set]:
    """The signatures each compiled function has now (compiled, or loaded from the cache), by
    module and name: what a process has compiled so far (tests/fusion/test_jit_cache.py checks
    that nothing after warm_up adds one, benchmarks/jit_compile.py counts them)."""
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": set(d.signatures) for d in DISPATCHERS}


def jit(func=None, *, inline: bool = False):
    """numba.njit(cache=True, no NRT) when enabled; the function unchanged otherwise.

    The function must not allocate arrays or return them (no NRT). inline=True: inlined into its
    callers at numba's IR level (small helpers of the per-sample step: no call overhead).
    """
    if func is None:
        return lambda f: jit(f, inline=inline)
    if NUMBA_ENABLED:
        opts = dict(cache=True, fastmath=False, error_model="numpy", _nrt=False)
        if inline:
            opts["inline"] = "always"
        previous = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = _CACHE_DIR  # read once, when njit sets up the function's cache
        try:
            dispatcher = numba.njit(**opts)(func)
            DISPATCHERS.append(dispatcher)
            return dispatcher
        finally:
            numba.config.CACHE_DIR = previous
    return func
