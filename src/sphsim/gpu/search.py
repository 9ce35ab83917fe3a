"""Neighbour search on the device: cells, a deterministic counting sort, a Verlet list.

The pair set is that of :func:`sphsim.neighbors.find_neighbors`: every (a, b) with
|x_a − x_b| < radius under the minimum image, self pairs included. Steps, all on the device:

1. the bounding box of the particles (a block reduction; a periodic axis spans [0, L)),
   read back as 2d numbers to size the grid (cells of side ≥ radius, a few ulps more, at
   most ``_MAX_CELLS_PER_PARTICLE`` per particle, as the CPU search);
2. a cell id per particle and an atomic count per cell; an exclusive prefix sum of the
   counts; an atomic scatter into cell order, then each cell's slice sorted by particle
   index — so the order, and with it every sum over a list row, does not depend on the
   scheduling of the atomics: a run is the same bit for bit every time;
3. a count pass over each particle's 3^d neighbour cells (on a periodic axis of fewer than
   three cells, each cell once: the minimum image is unique there since L ≥ 2·radius), the
   largest count read back (one integer) to size the list, and a fill pass.

The list is padded: ``nbr[j, a]`` (j < ``cnt[a]``) is a's j-th neighbour — the j-th entries
of consecutive particles are adjacent in memory, so a warp's loads of its rows coalesce.
Row order: by neighbour cell, then by particle index. A wall particle's row lists its fluid
neighbours only (the wall state, :func:`sphsim.gpu.sweeps.make_wall_state`, reads no
other): with a few wall layers around a small fluid, most of the list's memory otherwise.
"""
from __future__ import annotations

import math

import numpy as np
from numba import cuda, float64

from ..cells import grid_for_bounds
from ..neighbors import min_image
from .launch import TPB, block_max, block_min, blocks, grid_reduce_size

__all__ = ["DeviceNeighbors"]

_MAX_CELLS_PER_PARTICLE = 4
_SCAN_THREADS = 4096


@cuda.jit
def _bounds(x, n, dim, lo, hi):
    """lo[k] = min, hi[k] = max of the finite x[:n, k] (a grid-stride block reduction)."""
    sh = cuda.shared.array(TPB, float64)
    start = cuda.grid(1)
    stride = cuda.gridsize(1)
    for k in range(dim):
        vmin = math.inf
        vmax = -math.inf
        for a in range(start, n, stride):
            v = x[a, k]
            if math.isfinite(v):
                vmin = min(vmin, v)
                vmax = max(vmax, v)
        bmin = block_min(sh, vmin)
        bmax = block_max(sh, vmax)
        if cuda.threadIdx.x == 0:
            cuda.atomic.min(lo, k, bmin)
            cuda.atomic.max(hi, k, bmax)


@cuda.jit(device=True)
def _coord(v, lo, side, nc):
    """The cell coordinate of v along one axis, clamped (a NaN bins into cell 0)."""
    s = (v - lo) / side
    if not s >= 0.0:
        return 0
    if s >= nc:
        return nc - 1
    i = int(s)
    return i if i < nc else nc - 1


@cuda.jit
def _bin(x, n, dim, lo, side, ncell, cid, count):
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        c = 0
        for k in range(3):
            i = _coord(x[a, k], lo[k], side[k], ncell[k]) if k < dim else 0
            c = c * ncell[k] + i
        cid[a] = c
        cuda.atomic.add(count, c, 1)


@cuda.jit
def _scan_chunks(count, ncells, chunk, start, totals):
    for t in range(cuda.grid(1), -(-ncells // chunk), cuda.gridsize(1)):
        i0 = t * chunk
        s = 0
        for i in range(i0, min(i0 + chunk, ncells)):
            s += count[i]
            start[i + 1] = s
        totals[t] = s


@cuda.jit
def _scan_totals(totals, nt):
    if cuda.grid(1) == 0:
        s = 0
        for t in range(nt):
            v = totals[t]
            totals[t] = s
            s += v


@cuda.jit
def _scan_add(start, ncells, chunk, totals, count):
    for i in range(cuda.grid(1), ncells, cuda.gridsize(1)):
        start[i + 1] += totals[i // chunk]
        count[i] = 0    # (reused as the scatter's cursor)
    if cuda.grid(1) == 0:
        start[0] = 0


@cuda.jit
def _scatter(cid, n, start, cursor, order):
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        c = cid[a]
        order[start[c] + cuda.atomic.add(cursor, c, 1)] = a


@cuda.jit
def _sort_cells(start, ncells, order):
    """Insertion sort of each cell's slice by particle index (a cell holds a few dozen)."""
    for c in range(cuda.grid(1), ncells, cuda.gridsize(1)):
        s0 = start[c]
        for i in range(s0 + 1, start[c + 1]):
            v = order[i]
            j = i - 1
            while j >= s0 and order[j] > v:
                order[j + 1] = order[j]
                j -= 1
            order[j + 1] = v


def _make_walk(fill):
    FILL = bool(fill)

    # 14 arguments: a CUDA kernel takes its arrays and scalars one by one (the positions,
    # the cell grid, the sort and the outputs)
    @cuda.jit
    def walk(x, n, nf, dim, L, lo, side, ncell, start, order, r2max, cnt, nbr, maxcnt):
        # (14 parameters: the grid and the list of one search, all read by every thread)
        for a in range(cuda.grid(1), n, cuda.gridsize(1)):
            wall = a >= nf   # (a wall row lists fluid neighbours only: all the wall state reads)
            three = dim == 3
            xa0 = x[a, 0]
            xa1 = x[a, 1]
            xa2 = x[a, 2] if three else 0.0
            c0 = _coord(xa0, lo[0], side[0], ncell[0])
            c1 = _coord(xa1, lo[1], side[1], ncell[1])
            c2 = _coord(xa2, lo[2], side[2], ncell[2]) if three else 0
            m = 0
            n0, n1, n2 = ncell[0], ncell[1], ncell[2]
            all0 = L[0] > 0.0 and n0 < 3
            all1 = L[1] > 0.0 and n1 < 3
            all2 = L[2] > 0.0 and n2 < 3
            for i0 in range(n0 if all0 else 3):
                k0 = i0 if all0 else c0 - 1 + i0
                if L[0] > 0.0:
                    k0 = (k0 + n0) % n0
                elif k0 < 0 or k0 >= n0:
                    continue
                for i1 in range(n1 if all1 else 3):
                    k1 = i1 if all1 else c1 - 1 + i1
                    if L[1] > 0.0:
                        k1 = (k1 + n1) % n1
                    elif k1 < 0 or k1 >= n1:
                        continue
                    for i2 in range(n2 if all2 else 3):
                        k2 = i2 if all2 else c2 - 1 + i2
                        if L[2] > 0.0:
                            k2 = (k2 + n2) % n2
                        elif k2 < 0 or k2 >= n2:
                            continue
                        c = (k0 * n1 + k1) * n2 + k2
                        for s in range(start[c], start[c + 1]):
                            b = order[s]
                            if wall and b >= nf:
                                continue
                            d0 = min_image(xa0 - x[b, 0], L[0])
                            d1 = min_image(xa1 - x[b, 1], L[1])
                            r2 = d0 * d0 + d1 * d1
                            if three:
                                d2 = min_image(xa2 - x[b, 2], L[2])
                                r2 += d2 * d2
                            if r2 < r2max:
                                if FILL:
                                    nbr[m, a] = b
                                m += 1
            if not FILL:
                cnt[a] = m
                cuda.atomic.max(maxcnt, 0, m)

    return walk


_COUNT = _make_walk(False)
_FILL = _make_walk(True)


def grid_for(lo_x, hi_x, radius, L, n):
    """(lo, side, ncell) of the cell grid (3 entries; a 2D grid has one cell along z), as
    :func:`sphsim.cells.grid_for_bounds` sizes it, from the particles' bounding box, with at
    most ``_MAX_CELLS_PER_PARTICLE`` cells a particle."""
    d = L.shape[0]
    lo = np.zeros(3)
    side = np.ones(3)
    ncell = np.ones(3, dtype=np.int64)
    lo[:d], side[:d], ncell[:d] = grid_for_bounds(
        np.asarray(lo_x, dtype=float), np.asarray(hi_x, dtype=float), n, float(radius), L,
        1, max_cells_per_particle=_MAX_CELLS_PER_PARTICLE)
    return lo, side, ncell


class DeviceNeighbors:
    """The Verlet list of a fixed particle count on the device (see the module docstring).

    ``build(x)`` rebuilds it for device positions x (n, d); afterwards ``cnt`` (n,) and
    ``nbr`` (capacity, n) hold the rows and ``n_pairs`` their total (read back with the
    largest count, for the benchmarks' pair rate)."""

    def __init__(self, n: int, nf: int, dim: int, radius: float, L: np.ndarray):
        self.n = int(n)
        self.nf = int(nf)
        self.dim = int(dim)
        self.radius = float(radius)
        L3 = np.zeros(3)
        L3[:dim] = L
        self.L_host = np.asarray(L, dtype=float)
        self.L = cuda.to_device(L3)
        self.cnt = cuda.device_array(self.n, dtype=np.int32)
        self.cid = cuda.device_array(self.n, dtype=np.int64)
        self.order = cuda.device_array(self.n, dtype=np.int32)
        self.nbr = None
        self.capacity = 0
        self.max_count = 0
        self.n_cells = 0
        self._cells = None

    def cell_sort(self, x, n):
        """Counting sort of the first n rows of x into cells: (start, order) on the device
        (order[start[c]:start[c+1]] = the particles of cell c, by index)."""
        dim = self.dim
        lo = cuda.to_device(np.full(3, np.inf))
        hi = cuda.to_device(np.full(3, -np.inf))
        _bounds[grid_reduce_size(n), TPB](x, n, dim, lo, hi)
        lo_g, side, ncell = grid_for(lo.copy_to_host()[:dim], hi.copy_to_host()[:dim],
                                     self.radius, self.L_host, n)
        ncells = int(np.prod(ncell))
        if self._cells is None or self._cells[0] < ncells:
            cap = ncells + ncells // 4 + 16
            self._cells = (cap, cuda.device_array(cap + 1, dtype=np.int64),
                           cuda.device_array(cap, dtype=np.int32))
        _, start, count = self._cells
        _zero_int[blocks(ncells), TPB](count, ncells)
        lo_d, side_d, nc_d = cuda.to_device(lo_g), cuda.to_device(side), cuda.to_device(ncell)
        _bin[blocks(n), TPB](x, n, dim, lo_d, side_d, nc_d, self.cid, count)
        chunk = -(-ncells // min(_SCAN_THREADS, ncells))
        nt = -(-ncells // chunk)
        totals = cuda.device_array(nt, dtype=np.int64)
        _scan_chunks[blocks(nt), TPB](count, ncells, chunk, start, totals)
        _scan_totals[1, 1](totals, nt)
        _scan_add[blocks(ncells), TPB](start, ncells, chunk, totals, count)
        order = self.order if n == self.n else cuda.device_array(n, dtype=np.int32)
        _scatter[blocks(n), TPB](self.cid, n, start, count, order)
        _sort_cells[blocks(ncells), TPB](start, ncells, order)
        self.n_cells = ncells
        return (lo_d, side_d, nc_d), start, order

    def build(self, x):
        n = self.n
        grid, start, order = self.cell_sort(x, n)
        r2 = self.radius * self.radius
        maxc = cuda.to_device(np.zeros(1, dtype=np.int64))
        none = cuda.device_array((1, 1), dtype=np.int32)
        _COUNT[blocks(n), TPB](x, n, self.nf, self.dim, self.L, *grid, start, order, r2, self.cnt,
                               none, maxc)
        self.max_count = int(maxc.copy_to_host()[0])
        if self.max_count > self.capacity:
            # room for a tenth more, so that the next builds reuse the array
            self.capacity = self.max_count + self.max_count // 10 + 1
            self.nbr = None
            self.nbr = cuda.device_array((self.capacity, n), dtype=np.int32)
        _FILL[blocks(n), TPB](x, n, self.nf, self.dim, self.L, *grid, start, order, r2, self.cnt,
                              self.nbr, maxc)

    def n_pairs(self) -> int:
        """Σ_a cnt[a] (a read-back: for reports, not for the step)."""
        return int(self.cnt.copy_to_host().astype(np.int64).sum())

    def nbytes(self) -> int:
        return self.capacity * self.n * 4 + self.n * (4 + 8 + 4)


@cuda.jit
def _zero_int(a, n):
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        a[i] = 0
