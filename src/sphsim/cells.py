"""The cell grid of the neighbour search (:mod:`sphsim.neighbors`): cells of side at least
the search radius over the particles' bounds, particles binned and sorted by cell with a
counting sort, and each cell's neighbour cells as runs consecutive along the last axis, with
the image shift a periodic wrap implies. The search's sweeps, the MPI ranks' searches
(:mod:`sphsim.parallel.nlist`) and :func:`sphsim.neighbors.cell_order` share it."""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["grid_for_bounds"]

@njit(cache=True)
def _bin(x, lo, cell, ncell):
    n, d = x.shape
    cid = np.empty(n, dtype=np.int64)
    for a in range(n):
        c = 0
        for k in range(d):
            i = int((x[a, k] - lo[k]) / cell[k])
            if i >= ncell[k]:
                i = ncell[k] - 1
            elif i < 0:
                i = 0
            c = c * ncell[k] + i
        cid[a] = c
    return cid


@njit(cache=True)
def _counting_sort(cid, ncells):
    n = cid.shape[0]
    start = np.zeros(ncells + 1, dtype=np.int64)
    for a in range(n):
        start[cid[a] + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int32)
    for a in range(n):
        c = cid[a]
        order[fill[c]] = a
        fill[c] += 1
    return order, start


@njit(cache=True)
def _bounds(x):
    """Per-axis minimum and maximum of x (N ≥ 1, d), one pass (NumPy's axis-0 reductions
    on an (N, 2) array are strided and several times slower)."""
    n, d = x.shape
    lo = x[0].copy()
    hi = x[0].copy()
    for a in range(1, n):
        for k in range(d):
            v = x[a, k]
            lo[k] = min(lo[k], v)   # (branch-free: data-dependent branches mispredict)
            hi[k] = max(hi[k], v)
    return lo, hi


def _grid(x: np.ndarray, radius: float, L: np.ndarray, sub: int = 1):
    """Cell grid for positions x (N, d): lower corner, cell sides, cells per axis.

    Cells are at least radius/sub wide, with a relative margin of a few ulps per cell (far
    above the rounding of binning a coordinate), so that any pair closer than the radius is
    at most ``sub`` cells apart along every axis.
    """
    n, d = x.shape
    xmin, xmax = _bounds(x) if n else (np.zeros(d), np.ones(d))
    return grid_for_bounds(xmin, xmax, n, radius, L, sub)


def grid_for_bounds(xmin, xmax, n: int, radius: float, L: np.ndarray, sub: int = 1,
                    max_cells_per_particle: int | None = None):
    """The cell grid of :func:`_grid` for positions with per-axis bounds ``xmin``, ``xmax``
    (d,) and ``n`` particles in all: what a search over the union of several processes'
    particles uses (:mod:`sphsim.parallel`), from their reduced bounds and count."""
    d = L.shape[0]
    periodic = L > 0
    if np.any(periodic & (L < 2 * radius)):
        raise ValueError(f"periodic box {L[periodic]} shorter than twice the search radius "
                         f"{radius:g}: pairs would have several images")
    # Non-finite positions (a run blowing up inside a step, before its health check sees
    # it) are binned into edge cells rather than sizing the grid: the search stays defined
    # and the check after the step reports the blow-up.
    ok = np.isfinite(xmin) & np.isfinite(xmax)
    xmin, xmax = np.where(ok, xmin, 0.0), np.where(ok, xmax, 0.0)
    lo = np.where(periodic, 0.0, xmin)
    span = np.where(periodic, L, xmax - lo)
    side = np.full(d, radius / sub)
    cap = _MAX_CELLS_PER_PARTICLE if max_cells_per_particle is None else max_cells_per_particle
    while True:
        s = side * (1.0 + 16 * np.finfo(float).eps * (span / side + 2))
        # periodic axes: floor(L/side) cells of side L/ncell ≥ side; open axes: cells of
        # the minimum side, one more than the span needs so that the highest particle is in
        ncell_f = np.maximum(np.where(periodic, np.floor(L / s), np.floor(span / s) + 1), 1)
        # At most _MAX_CELLS_PER_PARTICLE cells a particle (and 4096): a sparse cloud
        # spread far (particles flung away by a blow-up, or a few in a huge box) would
        # otherwise ask for more cells than memory holds. Wider cells give the same pairs
        # (any pair within the radius is still at most `sub` cells apart), only more
        # candidates each; no run of a case here comes near the cap.
        if np.prod(ncell_f) <= max(cap * n, 4096):
            break
        side = side * 2.0
    ncell = ncell_f.astype(np.int64)
    cell = np.where(periodic, L / ncell, s)
    return lo, cell, ncell


@njit(cache=True)
def _sorted_coords(x, order):
    """Positions in cell order as (3, N) rows (zero-padded beyond d): contiguous candidates."""
    n, d = x.shape
    xs = np.zeros((3, n))
    for p in range(n):
        a = order[p]
        for k in range(d):
            xs[k, p] = x[a, k]
    return xs


@njit(cache=True)
def _stencil(c, ncell, L, sub, lo_c, hi_c, sh):
    """The neighbour cells of cell c as runs: run r is cells lo_c[r] … hi_c[r] (consecutive
    along the last axis) seen through the image shift sh[r] (3,). Offsets −sub … sub along
    every axis, in lexicographic order (axis 0 slowest). Where a periodic axis has fewer than
    2·sub + 1 cells, a cell is reached through both of its images: at most one of them can be
    within the radius (L ≥ 2 radius). Returns the number of runs."""
    d = ncell.shape[0]
    last = d - 1
    width = 2 * sub + 1
    idx = np.empty(d, dtype=np.int64)
    rem = c
    for k in range(last, -1, -1):
        idx[k] = rem % ncell[k]
        rem = rem // ncell[k]
    nrun = 0
    for s in range(width ** last):
        t = s
        flat = 0
        stride = ncell[last]
        ok = True
        s0 = 0.0
        s1 = 0.0
        for k in range(last - 1, -1, -1):
            off = t % width - sub
            t = t // width
            j = idx[k] + off
            shk = 0.0
            if j < 0:
                if L[k] > 0.0:
                    j += ncell[k]
                    shk = L[k]      # b lies near L, a near 0: x_a − x_b + L
                else:
                    ok = False
            elif j >= ncell[k]:
                if L[k] > 0.0:
                    j -= ncell[k]
                    shk = -L[k]
                else:
                    ok = False
            flat += j * stride
            stride *= ncell[k]
            if k == 0:
                s0 = shk
            else:
                s1 = shk
        if not ok:
            continue
        nl = ncell[last]
        il = idx[last] - sub
        ih = idx[last] + sub
        periodic = L[last] > 0.0
        for part in range(3):           # wrapped below, direct, wrapped above
            if part == 0:
                if not (periodic and il < 0):
                    continue
                lo, hi, shl = nl + il, nl - 1, L[last]
            elif part == 1:
                lo, hi, shl = max(il, 0), min(ih, nl - 1), 0.0
            else:
                if not (periodic and ih >= nl):
                    continue
                lo, hi, shl = 0, ih - nl, -L[last]
            lo_c[nrun] = flat + lo
            hi_c[nrun] = flat + hi
            sh[nrun, 0] = s0
            sh[nrun, 1] = s1
            sh[nrun, 2] = 0.0
            sh[nrun, last] = shl
            nrun += 1
    return nrun


_MAX_CELLS_PER_PARTICLE = 16   # see _grid

_SUB = 1     # cells per search radius (3^d stencil). Half-radius cells (5^d stencil) visit
             # fewer candidates, but their shorter runs make the sweeps slower
             # (see docs/performance.md)
