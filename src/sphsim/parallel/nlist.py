"""The neighbour rows of a rank's owned particles, equal to the single-process rows.

:func:`sphsim.neighbors.find_neighbors` lists a's neighbours by neighbour cell (the runs of
its 3^d stencil, in a fixed order) and, within a cell, by row index (a stable counting sort).
A rank's local state holds a subset of the particles (owned + halo) in another order; its
rows are the single-process rows when

- the cells are the same: the grid (:func:`sphsim.cells.grid_for_bounds`) comes from the
  bounds and count of all particles, reduced over the ranks;
- within a cell, candidates come in the order of their single-process row (``row``, a key
  each particle carries): the local particles are sorted by it before the counting sort;
- every neighbour of an owned particle is present, which the halo guarantees.

The separation test is the same floating-point operations, so the pair set and each row's
order are bit for bit those of one process, and so are the sums over them. Only owned
particles get rows (halo rows are empty: the sweeps pass over them at no cost).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..neighbors import (NeighborList, _bin, _counting_sort, _scan, _sorted_coords, _stencil,
                         grid_for_bounds, _SUB)

__all__ = ["local_rows", "global_grid"]


# A Numba kernel of 14 arguments: the sorted positions, the cell grid and the query and
# output arrays, which Numba takes as separate arrays and scalars.
@njit(cache=True, parallel=True)
def _rows(xs, L, ncell, sub, r2max, start, qslots, qcells, locals_of_slot, counts, qoff,
          indices, fill, chunk):
    """Count (fill=False: counts[q]) or write (fill=True: from qoff[q]) the neighbours of
    query q at sorted slot qslots[q] in cell qcells[q] (queries in slot order), in the order
    of find_neighbors' fill pass; the indices written are local rows (locals_of_slot).
    Branch-free as find_neighbors' passes: every candidate's slot goes into a per-chunk
    buffer, kept only if it is a neighbour; a prange over chunks of queries, the stencil
    reused while the cell stays the same."""
    d = ncell.shape[0]
    three = d == 3
    nmax = 3 * (2 * sub + 1) ** (d - 1)
    nq = qslots.shape[0]
    nchunk = (nq + chunk - 1) // chunk
    for ch in prange(nchunk):
        lo_c = np.empty(nmax, dtype=np.int64)
        hi_c = np.empty(nmax, dtype=np.int64)
        sh = np.zeros((nmax, 3))
        buf = np.empty(256 if fill else 0, dtype=np.int64)
        last = -1
        nrun = 0
        for q in range(ch * chunk, min(nq, (ch + 1) * chunk)):
            c = qcells[q]
            if c != last:
                nrun = _stencil(c, ncell, L, sub, lo_c, hi_c, sh)
                last = c
                if fill:
                    ncand = 0
                    for r in range(nrun):
                        ncand += start[hi_c[r] + 1] - start[lo_c[r]]
                    if ncand > buf.shape[0]:
                        buf = np.empty(2 * ncand, dtype=np.int64)
            p = qslots[q]
            xa0 = xs[0, p]
            xa1 = xs[1, p]
            xa2 = xs[2, p]
            m = 0
            for r in range(nrun):
                m = _scan(xs, start[lo_c[r]], start[hi_c[r] + 1], xa0, xa1, xa2, sh[r, 0],
                          sh[r, 1], sh[r, 2], r2max, buf, m, fill, three)
            if fill:
                o = qoff[q]
                for t in range(m):
                    indices[o + t] = locals_of_slot[buf[t]]
            else:
                counts[q] = m


def global_grid(comm, x: np.ndarray, radius: float, L: np.ndarray):
    """The search grid of all ranks' particles: bounds and count reduced over ``comm``
    (each rank passes the positions of the particles it owns)."""
    from mpi4py import MPI
    n, d = x.shape
    if n:
        lo, hi = x.min(axis=0), x.max(axis=0)
    else:
        lo, hi = np.full(d, np.inf), np.full(d, -np.inf)
    glo = np.empty(d)
    ghi = np.empty(d)
    comm.Allreduce(lo, glo, op=MPI.MIN)
    comm.Allreduce(hi, ghi, op=MPI.MAX)
    ntot = comm.allreduce(n, op=MPI.SUM)
    return grid_for_bounds(glo, ghi, ntot, radius, L, _SUB)


def local_rows(x0: np.ndarray, row: np.ndarray, owned: np.ndarray, grid, radius: float,
               L: np.ndarray) -> NeighborList:
    """A NeighborList over the local particles x0 (N, d) (the reference positions the
    search runs at) whose rows ``owned`` (local indices) are the single-process rows
    (see the module docstring); every other row is empty. ``row`` (N,) int64: each
    particle's single-process row; ``grid``: :func:`global_grid`."""
    lo, cell, ncell = grid
    n = x0.shape[0]
    perm = np.argsort(row, kind="stable")
    xp = np.ascontiguousarray(x0[perm])
    cid = _bin(xp, lo, cell, ncell)
    order, start = _counting_sort(cid, int(np.prod(ncell)))
    xs = _sorted_coords(xp, order)
    locals_of_slot = perm[order].astype(np.int32)       # slot -> local row
    slot_of_local = np.empty(n, dtype=np.int64)
    slot_of_local[locals_of_slot] = np.arange(n)
    owned = np.asarray(owned, dtype=np.int64)
    slots = np.sort(slot_of_local[owned])               # queries in cell order
    q_rows = locals_of_slot[slots].astype(np.int64)
    q_cells = cid[order][slots] if n else np.empty(0, np.int64)
    r2 = float(radius) ** 2
    counts = np.zeros(slots.shape[0], dtype=np.int64)
    none = np.empty(0, dtype=np.int32)
    chunk = max(1, min(2048, slots.shape[0] // 32))
    _rows(xs, L, ncell, _SUB, r2, start, slots, q_cells, locals_of_slot, counts,
          np.empty(0, np.int64), none, False, chunk)
    per_row = np.zeros(n, dtype=np.int64)
    per_row[q_rows] = counts
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(per_row, out=offsets[1:])
    indices = np.empty(int(offsets[-1]), dtype=np.int32)
    _rows(xs, L, ncell, _SUB, r2, start, slots, q_cells, locals_of_slot, counts,
          offsets[q_rows], indices, True, chunk)
    return NeighborList(offsets=offsets, indices=indices, radius=float(radius), box=L)
