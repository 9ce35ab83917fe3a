"""Checked reading of HDF5 attributes and datasets, and JSON in attributes.

Readers parse only numbers, strings and JSON (nothing is evaluated or unpickled), and every
check fails with an :class:`~sphsim.io.OutputError` whose one-line message names the file,
the object and what is wrong with it.
"""
from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .files import OutputError, _one_line

# Errors h5py, numpy and json raise on a damaged file; turned into OutputError.
_READ_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError,
                AttributeError)


def _jsonable(obj: Any, where: str) -> Any:
    """``obj`` with tuples as lists and numpy values as Python ones; OutputError if not data."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, Enum):
        return _jsonable(obj.value, where)
    if isinstance(obj, (int, float)):
        return obj
    if isinstance(obj, np.generic):
        return _jsonable(obj.item(), where)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), where)
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if isinstance(k, (np.integer, np.str_)):
                k = k.item()
            if not isinstance(k, (str, int)) or isinstance(k, bool):
                raise OutputError(f"{where}: key {k!r} is not a string")
            out[str(k)] = _jsonable(v, f"{where}[{k!r}]")
        return out
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise OutputError(f"{where}: cannot store a {type(obj).__name__} as JSON")


def _to_json(obj: Any, where: str) -> str:
    if not isinstance(obj, dict):
        raise OutputError(f"{where} must be a dict, got {type(obj).__name__}")
    return json.dumps(_jsonable(obj, where), sort_keys=True)


def _from_json(text: Any, where: str) -> dict:
    if isinstance(text, bytes):
        text = text.decode("utf-8")
    if not isinstance(text, str):
        raise OutputError(f"{where} is not a string")
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise OutputError(f"{where} is not valid JSON ({_one_line(exc)})") from None
    if not isinstance(obj, dict):
        raise OutputError(f"{where} is not a JSON object")
    return obj



def _check_name(name: Any, where: str) -> str:
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise OutputError(f"{where}: {name!r} is not a valid array name")
    return name


def _attr(obj, name: str, where: str):
    if name not in obj.attrs:
        raise OutputError(f"{where}: missing attribute '{name}'")
    return obj.attrs[name]


def _attr_int(obj, name: str, where: str) -> int:
    v = _attr(obj, name, where)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise OutputError(f"{where}: attribute '{name}' is not an integer")
    return int(v)


def _attr_float(obj, name: str, where: str) -> float:
    v = _attr(obj, name, where)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                             np.floating)):
        raise OutputError(f"{where}: attribute '{name}' is not a number")
    return float(v)


def _attr_str(obj, name: str, where: str) -> str:
    v = _attr(obj, name, where)
    if isinstance(v, bytes):
        v = v.decode("utf-8", errors="replace")
    if not isinstance(v, str):
        raise OutputError(f"{where}: attribute '{name}' is not a string")
    return v


def _dataset(group, name: str, where: str) -> h5py.Dataset:
    obj = group.get(name)
    if not isinstance(obj, h5py.Dataset):
        raise OutputError(f"{where}: missing dataset '{name}'")
    return obj


def _check_dataset(ds: h5py.Dataset, where: str, *, dtype=None, shape=None) -> None:
    """Shape and dtype as expected, and its bytes really stored (not a bare header; a
    virtual dataset stores none: its sources are checked by the caller)."""
    if ds.shape is None:
        raise OutputError(f"{where}: empty dataspace")
    if dtype is not None and ds.dtype != np.dtype(dtype):
        raise OutputError(f"{where}: dtype {ds.dtype}, expected {np.dtype(dtype)}")
    if ds.dtype.kind not in "biufc":
        raise OutputError(f"{where}: dtype {ds.dtype} is not numeric")
    if shape is not None and ds.shape != tuple(shape):
        raise OutputError(f"{where}: shape {ds.shape}, expected {tuple(shape)}")
    nbytes = int(np.prod(ds.shape, dtype=np.int64)) * ds.dtype.itemsize
    if nbytes and not ds.is_virtual and ds.id.get_storage_size() < nbytes:
        raise OutputError(f"{where}: data missing ({ds.id.get_storage_size()} of "
                          f"{nbytes} bytes stored)")

