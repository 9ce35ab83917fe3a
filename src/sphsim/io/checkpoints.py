"""Checkpoints: ``DIR/checkpoint.h5``, the latest restart point, read back bit for bit.

Written like every output file (tmp, fsync, rename), with a CRC-32 per array; read back
with every attribute, shape, dtype and checksum checked.
"""
from __future__ import annotations

import math
import zlib
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..state import ParticleState
from .attrs import (_READ_ERRORS, _attr, _attr_float, _attr_int, _attr_str, _check_dataset,
                    _check_name, _dataset, _from_json, _to_json)
from .files import CHECKPOINT_FILE, CHECKPOINT_FORMAT, OutputError, _atomic_h5, _one_line

_STATE_FIELDS = ("x", "u", "m", "rho", "p", "kind")


def _named_arrays(arrays: dict, where: str) -> dict[str, np.ndarray]:
    if not isinstance(arrays, dict):
        raise OutputError(f"{where} must be a dict of arrays")
    out = {}
    for k, v in arrays.items():
        _check_name(k, where)
        a = np.asarray(v)
        if a.dtype.kind not in "biufc":
            raise OutputError(f"{where}[{k!r}]: dtype {a.dtype} is not numeric")
        out[k] = a
    return out


def _check_state_values(x, u, m, rho, p, time: float, step: int, where: str) -> None:
    for name, a in (("x", x), ("u", u), ("m", m), ("rho", rho), ("p", p)):
        if not np.all(np.isfinite(a)):
            raise OutputError(f"{where}: state.{name} holds non-finite values")
    if not math.isfinite(time):
        raise OutputError(f"{where}: state.time {time} is not finite")
    if step < 0:
        raise OutputError(f"{where}: state.step {step} is negative")


def _crc(a: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(a).data)


def write_checkpoint(out_dir, state: ParticleState, *, meta: dict,
                     arrays: dict[str, np.ndarray] | None = None) -> Path:
    """Write ``DIR/checkpoint.h5`` atomically; returns its path.

    Parameters
    ----------
    out_dir : path
        Output directory (created if missing).
    state : ParticleState
        Stored in full: x, u, m, rho, p, kind, time, step and every ``state.extra`` array.
    meta : dict
        JSON-safe run data (configuration, schedules' counters...), stored as JSON.
    arrays : dict of str to ndarray, optional
        Further numeric arrays to restore (e.g. integrator history).

    Notes
    -----
    Layout: root attributes format, sphsim_version, time, step, n, dim, meta (JSON);
    groups ``state`` (x, u, m, rho, p, kind), ``extra`` and ``arrays``. Each dataset
    carries a ``crc32`` attribute of its bytes.
    """
    out = Path(out_dir)
    where = str(out / CHECKPOINT_FILE)
    if not isinstance(state, ParticleState):
        raise OutputError(f"{where}: expected a ParticleState, got {type(state).__name__}")
    meta_json = _to_json(meta, "meta")
    extra = _named_arrays(state.extra, "state.extra")
    more = _named_arrays(arrays if arrays is not None else {}, "arrays")
    time, step = float(state.time), int(state.step)
    _check_state_values(state.x, state.u, state.m, state.rho, state.p, time, step, where)
    core = {k: getattr(state, k) for k in _STATE_FIELDS}
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {out}: {_one_line(exc)}") from None

    def build(f):
        a = f.attrs
        a["format"], a["sphsim_version"] = CHECKPOINT_FORMAT, __version__
        a["time"], a["step"] = time, np.int64(step)
        a["n"], a["dim"] = np.int64(state.n), np.int64(state.dim)
        a["meta"] = meta_json
        for group, items in (("state", core), ("extra", extra), ("arrays", more)):
            g = f.create_group(group)
            for k, v in items.items():
                ds = g.create_dataset(k, data=v)
                ds.attrs["crc32"] = np.int64(_crc(v))

    # v110: superblock 3 and object headers with checksums on the metadata
    _atomic_h5(out / CHECKPOINT_FILE, build, libver=("v110", "v110"))
    return out / CHECKPOINT_FILE


def _read_checked(ds: h5py.Dataset, where: str, **expect) -> np.ndarray:
    _check_dataset(ds, where, **expect)
    a = np.asarray(ds[()])
    crc = _attr_int(ds, "crc32", where)
    if _crc(a) != crc:
        raise OutputError(f"{where}: checksum mismatch (corrupted data)")
    return a


def _read_group(f: h5py.File, name: str, where: str) -> dict[str, np.ndarray]:
    g = f.get(name)
    if not isinstance(g, h5py.Group):
        raise OutputError(f"{where}: missing group '{name}'")
    return {k: _read_checked(_dataset(g, k, where), f"{where}:/{name}/{k}") for k in g}


def read_checkpoint(out_dir) -> tuple[ParticleState, dict, dict[str, np.ndarray]]:
    """Read ``DIR/checkpoint.h5``, checking everything; returns (state, meta, arrays).

    Raises
    ------
    OutputError
        Missing, unreadable, truncated or inconsistent checkpoint.
    """
    out = Path(out_dir)
    path = out / CHECKPOINT_FILE
    where = str(path)
    if not path.is_file():
        raise OutputError(f"no checkpoint in {out} (missing {CHECKPOINT_FILE})")
    try:
        f = h5py.File(path, "r")
    except _READ_ERRORS as exc:
        raise OutputError(f"{where}: not a readable HDF5 file ({_one_line(exc)})") from None
    try:
        with f:
            fmt = _attr_str(f, "format", where)
            if fmt != CHECKPOINT_FORMAT:
                raise OutputError(f"{where}: format {fmt!r}, expected {CHECKPOINT_FORMAT!r}")
            n, dim = _attr_int(f, "n", where), _attr_int(f, "dim", where)
            if dim not in (2, 3) or n < 0:
                raise OutputError(f"{where}: n = {n}, dim = {dim} (dim must be 2 or 3)")
            time, step = _attr_float(f, "time", where), _attr_int(f, "step", where)
            meta = _from_json(_attr(f, "meta", where), f"{where}: attribute 'meta'")
            g = f.get("state")
            if not isinstance(g, h5py.Group):
                raise OutputError(f"{where}: missing group 'state'")
            core = {}
            for k in _STATE_FIELDS:
                shape = (n, dim) if k in ("x", "u") else (n,)
                dtype = np.int8 if k == "kind" else np.float64
                core[k] = _read_checked(_dataset(g, k, where), f"{where}:/state/{k}",
                                        dtype=dtype, shape=shape)
            extra = _read_group(f, "extra", where)
            arrays = _read_group(f, "arrays", where)
    except OutputError:
        raise
    except _READ_ERRORS as exc:
        raise OutputError(f"{where}: damaged checkpoint ({_one_line(exc)})") from None
    _check_state_values(core["x"], core["u"], core["m"], core["rho"], core["p"],
                        time, step, where)
    try:
        state = ParticleState(**core, time=time, step=step, extra=extra)
    except ValueError as exc:
        raise OutputError(f"{where}: {_one_line(exc)}") from None
    return state, meta, arrays
