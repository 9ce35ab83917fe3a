"""How the hot loops are compiled: 512-bit vectors on CPUs with AVX-512.

LLVM tunes Intel's AVX-512 processors to prefer 256-bit vectors (``prefer-256-bit``: on
the first AVX-512 Xeons the clock dropped while 512-bit instructions ran). The sweeps of
:mod:`sphsim.forces` are vectorised gathers over neighbour lists, and on this project's
machine (a Sapphire-Rapids-class Xeon that LLVM reports as ``rocketlake``) their 512-bit
form is faster, the density sweep most (see docs/performance.md).

So, when this package is imported, unless the user has set ``NUMBA_CPU_NAME`` or
``NUMBA_CPU_FEATURES`` (either leaves Numba's target to them), sphsim asks Numba for the
host's own features with ``-prefer-256-bit`` appended, on hosts that have AVX-512
(elsewhere nothing changes). It does so through ``NUMBA_CPU_FEATURES``, so processes started
from this one (a resume, a benchmark's child) compile the same way. Numba keys its on-disk
cache by the feature string, so code compiled either way is kept apart.

This must happen before Numba compiles its first function in the process: Numba fixes its
target when it first compiles. If something else compiled first, the setting cannot take
effect; :func:`vector_setting` then reports ``"default (numba was initialised first)"`` and a
warning says so once. Results depend on the vector width at round-off (the neighbour sums
are associated differently), so a run and its resume are bit for bit the same only when
both are compiled the same way — as they are whenever sphsim is imported before any other
Numba code is compiled (``sphsim run`` / ``resume`` always are).

The on-disk cache (``cache=True``) is kept per source file: Numba checks the timestamp of
the file that defines a function, not of the files whose functions it inlines or calls. A
change to a kernel table's evaluation in :mod:`sphsim.kernels` would leave the sweeps of
:mod:`sphsim.forces` loading the code compiled before it. So at import the package's
sources are hashed, and when the hash differs from the one the cache was made with
(``__pycache__/sphsim-sources``), the package's cached machine code is removed and compiled
afresh (an installed release, whose sources do not change, compiles once). Where
``NUMBA_CACHE_DIR`` moves the cache elsewhere, that cache is the user's to manage.
"""
from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

__all__ = ["vector_setting"]

_WIDE = ",-prefer-256-bit"
_state = {"applied": False, "reason": "no AVX-512"}


def _configure() -> None:
    if "NUMBA_CPU_NAME" in os.environ or "NUMBA_CPU_FEATURES" in os.environ:
        # the user's choice, or this setting inherited by a child process
        _state["applied"] = os.environ.get("NUMBA_CPU_FEATURES", "").endswith(_WIDE)
        _state["reason"] = "set by NUMBA_CPU_NAME / NUMBA_CPU_FEATURES"
        return
    try:
        import llvmlite.binding as ll
        feats = ll.get_host_cpu_features()
    except Exception as exc:  # no host feature query: leave Numba's default
        _state["reason"] = f"host features unavailable ({exc.__class__.__name__})"
        return
    if not feats.get("avx512f", False):
        return
    from numba.core import config
    from numba.core.registry import cpu_target
    if "_toplevel_target_context" in cpu_target.__dict__:   # Numba has compiled already
        _state["reason"] = "numba was initialised first"
        warnings.warn("sphsim: Numba compiled code before sphsim was imported, so its "
                      "sweeps use 256-bit vectors on this AVX-512 CPU (slower; results "
                      "differ at round-off from a run compiled with 512-bit vectors). "
                      "Import sphsim first to avoid this.", RuntimeWarning, stacklevel=3)
        return
    os.environ["NUMBA_CPU_FEATURES"] = feats.flatten() + _WIDE
    config.reload_config()
    _state["applied"] = True
    _state["reason"] = "AVX-512 host"


def vector_setting() -> str:
    """The vector width the sweeps were set up with in this process, and why."""
    return ("512" if _state["applied"] else "default") + f" ({_state['reason']})"


def _refresh_cache() -> None:
    """Remove the package's cached machine code if its sources changed (module docstring)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent
    try:
        sources = sorted(root.rglob("*.py"))
        digest = hashlib.sha256()
        for f in sources:
            digest.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
        stamp = root / "__pycache__" / "sphsim-sources"
        new = digest.hexdigest()
        if stamp.is_file() and stamp.read_text() == new:
            return
        for cached in [*root.rglob("__pycache__/*.nbi"), *root.rglob("__pycache__/*.nbc")]:
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}")
        tmp.write_text(new)
        os.replace(tmp, stamp)   # (atomic: a process started alongside reads one or the other)
    except OSError:   # a read-only install: Numba keeps its cache elsewhere, if at all
        pass


_refresh_cache()
_configure()
