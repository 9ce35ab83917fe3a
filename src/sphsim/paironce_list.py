"""§5: the pair-once neighbour list — the form of the Verlet list that the pair-once sweep
(:mod:`sphsim.paironce`) traverses: the fluid rows cut into blocks of consecutive rows,
each row listing first its one-sided neighbours (outside its block, walls included), then
its two-sided ones (in its block, b > a). The blocks depend on the particle order and the
list alone, never on the thread count, so that the sweep's results do not either.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .neighbors import reuse_indices
from .threads import equal_work_ranges

__all__ = ["BLOCK", "PairOnceList", "block_bounds", "pair_once_list"]

# Rows a block, about, per dimension: a constant, so that the blocks (and the bits) do not
# depend on the thread count. Large enough that most of a particle's neighbours share its block
# (a cell-ordered block of B rows is a slab of cells; the pairs that leave it are about
# 0.4 × search radius / slab thickness of them), small enough that two threads share the
# blocks of the cavity at nx = 100 (10^4 rows) and of a 3D box of 10^5 evenly enough
# (see docs/performance.md).
BLOCK = {2: 2048, 3: 8192}


class PairOnceList(NamedTuple):
    """The neighbour list of the pair-once sweep (see the module docstring): row a is
    indices[offsets[a]:offsets[a + 1]], its one-sided neighbours before ``split[a]``, its
    two-sided ones from there; fluid rows only."""

    bounds: np.ndarray     # (blocks + 1,) int64: block k is rows bounds[k] … bounds[k+1] − 1
    offsets: np.ndarray    # (n_fluid + 1,) int64
    split: np.ndarray      # (n_fluid,) int64
    indices: np.ndarray    # (entries,) int32
    tasks: np.ndarray      # (TASKS + 1,) int64: row ranges of about equal one-sided entries
    longest: int = 0       # the most two-sided entries of a row (the scratch row's length)


@njit(cache=True, parallel=True)
def _count_fluid_entries(offsets, indices, n_fluid, counts):
    """counts[a + 1]: the fluid neighbours (b < n_fluid) in row a, for a < n_fluid."""
    for a in prange(n_fluid):
        c = 0
        for j in range(offsets[a], offsets[a + 1]):
            c += indices[j] < n_fluid
        counts[a + 1] = c


def block_bounds(offsets: np.ndarray, indices: np.ndarray, n_fluid: int,
                 block: int) -> np.ndarray:
    """Bounds (blocks + 1,) of the blocks of the fluid rows: 2 ⌈n_fluid / (2 block)⌉ blocks
    of consecutive rows (an even number, at least two: two threads share them evenly),
    each with about equal fluid entries in the CSR list (``offsets``, ``indices``; a row
    counted as one entry more)."""
    if block < 1:
        raise ValueError(f"block must be ≥ 1, got {block}")
    n_blocks = 2 * max(1, -(-n_fluid // (2 * block)))
    cum = np.zeros(n_fluid + 1, dtype=np.int64)
    _count_fluid_entries(offsets, indices, n_fluid, cum)
    np.cumsum(cum, out=cum)
    return equal_work_ranges(cum, 0, n_fluid, n_blocks)


@njit(cache=True, parallel=True)
def _count_rows(offsets, indices, bounds, counts):
    """counts[a]: the entries row a keeps (all but lo ≤ b ≤ a, lo its block's first row)."""
    for k in prange(bounds.shape[0] - 1):
        lo = bounds[k]
        for a in range(lo, bounds[k + 1]):
            c = 0
            for j in range(offsets[a], offsets[a + 1]):
                b = indices[j]
                c += (b < lo) | (b > a)
            counts[a] = c


@njit(cache=True, parallel=True)
def _fill_rows(offsets, indices, bounds, out_offsets, split, out):
    """Row a of the pair-once list: one-sided entries, then two-sided ones, in list order."""
    for k in prange(bounds.shape[0] - 1):
        lo, hi = bounds[k], bounds[k + 1]
        for a in range(lo, hi):
            o = out_offsets[a]
            for j in range(offsets[a], offsets[a + 1]):
                b = indices[j]
                if b < lo or b >= hi:
                    out[o] = b
                    o += 1
            split[a] = o
            for j in range(offsets[a], offsets[a + 1]):
                b = indices[j]
                if a < b < hi:
                    out[o] = b
                    o += 1


def pair_once_list(offsets: np.ndarray, indices: np.ndarray, n_fluid: int, block: int,
                   reuse: PairOnceList | None = None) -> PairOnceList:
    """The :class:`PairOnceList` of the CSR list (``offsets``, ``indices``) for blocks of
    about ``block`` rows (:func:`block_bounds`). ``reuse``: a list no longer needed, whose
    arrays are overwritten where they are large enough (as
    :func:`sphsim.neighbors.find_neighbors` does)."""
    bounds = block_bounds(offsets, indices, n_fluid, block)
    ok = reuse is not None and reuse.offsets.shape == (n_fluid + 1,)
    out_offsets = reuse.offsets if ok else np.empty(n_fluid + 1, dtype=np.int64)
    split = reuse.split if ok else np.empty(n_fluid, dtype=np.int64)
    out_offsets[0] = 0
    _count_rows(offsets, indices, bounds, out_offsets[1:])
    np.cumsum(out_offsets[1:], out=out_offsets[1:])
    n = int(out_offsets[-1])
    out = reuse_indices(None if reuse is None else reuse.indices, n, indices.dtype)
    _fill_rows(offsets, indices, bounds, out_offsets, split, out)
    one = np.zeros(n_fluid + 1, dtype=np.int64)   # the one-sided entries, cumulated
    np.cumsum(split - out_offsets[:-1], out=one[1:])
    longest = int((out_offsets[1:] - split).max()) if n_fluid else 0
    return PairOnceList(bounds=bounds, offsets=out_offsets, split=split, indices=out,
                        tasks=equal_work_ranges(one, 0, n_fluid), longest=longest)
