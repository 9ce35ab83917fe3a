"""Neighbour search: cell-linked lists (counting sort) and compressed neighbour lists.

Every pair (a, b) with |x_a − x_b| < radius is found, the self pair (a, a) included, in
O(N) time and memory:

1. particles are binned into cubic cells of side ≥ radius (a few ulps more, so that binning
   round-off cannot put a pair closer than the radius more than one cell apart) and sorted by
   cell with a counting sort (``order`` lists particles cell by cell, ``start`` indexes it;
   the grid is :mod:`sphsim.cells`);
2. each cell's 3^d neighbour cells are walked as 3^(d−1) runs of cells consecutive along the
   last axis (contiguous in the sorted order), each with the image shift (0 or ±L per axis)
   that a periodic wrap implies; where a periodic axis has only two cells, the other cell is
   visited through both of its images, of which at most one can be within the radius;
3. a gather (branch-free; a ``prange`` over ranges of cells of about equal work, each row
   written by one thread, no atomics) writes the compressed sparse rows ``offsets`` (N+1,)
   int64 and ``indices`` (n_pairs,) int32: in two passes (count, prefix sum, fill) for a new
   list, in one where the list being replaced is given, each range of cells staging its rows
   in a span sized from the old rows and the rows then copied into place. Row a
   lists a's neighbours in a fixed, deterministic order (by neighbour cell, then by
   position in the counting sort). With ``n_full``, the rows from n_full on list only
   their neighbours below it, in the same order (a wall particle's fluid neighbours).

Separations are x_a − x_b plus the run's shift, the same floating-point operations as
:func:`min_image` performs, so the pair set is bit-for-bit the one a minimum-image brute force
finds.

Periodic boxes: ``box`` is None (all axes open) or an array (d,) of box lengths with the lower
corner at the origin; an entry ≤ 0 or inf marks an open axis. Positions in periodic axes must
lie in [0, L) (see :func:`wrap`); distances use the minimum image, so a periodic length must be
at least twice the radius (checked), which makes every pair's image unique.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .cells import (_SUB, _bin, _bounds, _counting_sort, _grid, _sorted_coords,  # noqa: F401
                    _stencil, grid_for_bounds)
from .threads import TASKS, equal_work_ranges

__all__ = ["NeighborList", "find_neighbors", "cell_order", "wrap", "periodic_lengths",
           "min_image", "reuse_indices"]

def periodic_lengths(box, dim: int) -> np.ndarray:
    """Box lengths as a float array (d,), 0 marking an open axis."""
    if box is None:
        return np.zeros(dim)
    L = np.asarray(box, dtype=float).reshape(-1)
    if L.size == 1 and dim > 1:
        L = np.full(dim, L[0])
    if L.size != dim:
        raise ValueError(f"box has {L.size} lengths, positions are {dim}-dimensional")
    return np.where(np.isfinite(L) & (L > 0), L, 0.0)


def wrap(x: np.ndarray, box) -> np.ndarray:
    """A copy of x (N, d) with periodic coordinates wrapped into [0, L)."""
    x = np.array(x, dtype=float, copy=True, order="C")
    if x.ndim != 2:
        raise ValueError(f"positions must have shape (N, d), got {x.shape}")
    _wrap_inplace(x, periodic_lengths(box, x.shape[1]))
    return x


@njit(cache=True)
def _wrap_inplace(x, L):
    n, d = x.shape
    for a in range(n):
        for k in range(d):
            if L[k] > 0.0 and not 0.0 <= x[a, k] < L[k]:   # (inside: v % L is v)
                v = x[a, k] % L[k]   # Python's (and np.mod's) floor modulo
                x[a, k] = 0.0 if v >= L[k] else v  # the modulo can round up to L


@njit(cache=True, inline="always")
def min_image(dx, L):
    """Minimum-image component of a separation for box length L (0 = open axis)."""
    if L > 0.0:
        if dx > 0.5 * L:
            dx -= L
        elif dx < -0.5 * L:
            dx += L
    return dx


@dataclass
class NeighborList:
    """Compressed neighbour rows: neighbours of a are indices[offsets[a]:offsets[a+1]].

    ``radius`` is the search radius, ``box`` the periodic lengths (d,) (0 = open);
    ``tasks``, where a list is made for a parallel loop over some of its rows, the bounds
    of ranges of those rows of about equal work (:func:`sphsim.threads.equal_work_ranges`); ``n_full``,
    where known, the row from which on a row lists only its neighbours below it
    (:func:`find_neighbors`).
    """

    offsets: np.ndarray
    indices: np.ndarray
    radius: float
    box: np.ndarray
    tasks: np.ndarray | None = None
    n_full: int | None = None
    scratch: np.ndarray | None = None   # the staging buffer of the next rebuild (find_neighbors)

    @property
    def n_pairs(self) -> int:
        return int(self.offsets[-1])

    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def nbytes(self) -> int:
        """The list's memory, its staging buffer included."""
        extra = 0 if self.scratch is None else self.scratch.nbytes
        return self.offsets.nbytes + self.indices.nbytes + extra




def _cell_tasks(start: np.ndarray, full_end: np.ndarray) -> np.ndarray:
    """The cells cut into ranges of about equal search work for the sweep's ``prange``
    (:func:`sphsim.threads.equal_work_ranges`): a full row counts 16, a row of only the full rows'
    neighbours 1 (it scans a few of its cells' particles, where a full row scans some
    thousand candidates). At least :data:`TASKS` ranges, and one per 64 cells where there
    are more (a task's buffers stay in cache)."""
    ncells = start.shape[0] - 1
    full = full_end - start[:-1]
    cum = np.zeros(ncells + 1, dtype=np.int64)
    np.cumsum(15 * full + (start[1:] - start[:-1]), out=cum[1:])
    return equal_work_ranges(cum, 0, ncells, max(TASKS, ncells // 64), row_cost=0)


@njit(cache=True, parallel=True)
def _full_ends(order, start, n_full):
    """For every cell c, the end of its run of rows < n_full: the counting sort keeps a
    cell's particles in index order, so they come first."""
    ncells = start.shape[0] - 1
    out = np.empty(ncells, dtype=np.int64)
    for c in prange(ncells):
        e = start[c]
        while e < start[c + 1] and order[e] < n_full:
            e += 1
        out[c] = e
    return out


# (14 arguments: one particle's position and one run's shift as scalars, as the sweep's
# candidate loop holds them; inlined into it)
@njit(cache=True, inline="always")
def _scan(xs, i0, i1, xa0, xa1, xa2, s0, s1, s2, r2max, buf, m, fill, three):
    """Candidates i0 … i1 − 1 (sorted positions) of a particle at (xa0, xa1, xa2) seen
    through the shift (s0, s1, s2): its neighbour count m advanced by those within the
    radius, their positions written to buf where ``fill`` (branch-free: every candidate is
    written, and kept only if it is a neighbour)."""
    for i in range(i0, i1):
        # (x_a − x_b) + shift: min_image's operations
        dx0 = (xa0 - xs[0, i]) + s0
        dx1 = (xa1 - xs[1, i]) + s1
        r2 = dx0 * dx0 + dx1 * dx1
        if three:
            dx2 = (xa2 - xs[2, i]) + s2
            r2 += dx2 * dx2
        if fill:
            buf[m] = i
        m += r2 < r2max
    return m


def _make_sweep_cells(three: bool):
    """The count/fill/staged sweep for 3D positions (``three``) or for d ≤ 2, where the
    padded third axis is dropped at compile time (faster, with the same pair set and order:
    see docs/performance.md)."""
    THREE = bool(three)

    @njit(cache=True, parallel=True)
    def sweep_cells(xs, L, ncell, sub, r2max, order, start, full_end, n_full, counts, offsets,
                    indices, mode, tasks, tpos, rowpos, tfail):
        """One pass over the candidates of every particle, a prange over the cell ranges
        ``tasks``; a particle a ≥ n_full scans only the rows < n_full of each cell (its
        first full_end[c] − start[c]). ``mode`` COUNT: counts[a]; FILL: the rows into
        indices from offsets[a]; STAGED: counts[a], and each task's rows one after the other
        into its own span tpos[t] … tpos[t+1] of ``indices`` (a staging buffer), row a from
        rowpos[a] — or, once the span is full, rowpos[a] = −1 and tfail[t] = 1 (the task is
        filled again later).

        Every mode is branch-free in the candidate loop: the count adds the comparison,
        the fill writes every candidate's sorted position into a per-task buffer and
        advances past it only if it is a neighbour, then copies the row out through
        ``order`` (a data-dependent branch there mispredicted on about a third of the
        candidates and made the fill three times slower than the count)."""
        d = ncell.shape[0]
        nmax = 3 * (2 * sub + 1) ** (d - 1)
        write = mode != COUNT
        for t in prange(tasks.shape[0] - 1):
            lo_c = np.empty(nmax, dtype=np.int64)
            hi_c = np.empty(nmax, dtype=np.int64)
            sh = np.zeros((nmax, 3))
            buf = np.empty(256 if write else 0, dtype=indices.dtype)
            pos = tpos[t] if mode == STAGED else 0
            end = tpos[t + 1] if mode == STAGED else 0
            for c in range(tasks[t], tasks[t + 1]):
                if start[c] == start[c + 1]:
                    continue
                nrun = _stencil(c, ncell, L, sub, lo_c, hi_c, sh)
                if write:
                    ncand = 0
                    for r in range(nrun):
                        ncand += start[hi_c[r] + 1] - start[lo_c[r]]
                    if ncand > buf.shape[0]:
                        buf = np.empty(2 * ncand, dtype=indices.dtype)
                for p in range(start[c], start[c + 1]):
                    xa0 = xs[0, p]
                    xa1 = xs[1, p]
                    xa2 = xs[2, p] if THREE else 0.0
                    m = 0
                    if order[p] < n_full:     # a full row: every candidate of each run
                        for r in range(nrun):
                            m = _scan(xs, start[lo_c[r]], start[hi_c[r] + 1], xa0, xa1, xa2,
                                      sh[r, 0], sh[r, 1], sh[r, 2], r2max, buf, m, write,
                                      THREE)
                    else:                     # the rows < n_full of each cell of each run
                        for r in range(nrun):
                            for cc in range(lo_c[r], hi_c[r] + 1):
                                m = _scan(xs, start[cc], full_end[cc], xa0, xa1, xa2,
                                          sh[r, 0], sh[r, 1], sh[r, 2], r2max, buf, m, write,
                                          THREE)
                    a = order[p]
                    if mode == COUNT:
                        counts[a] = m
                    elif mode == FILL:
                        o = offsets[a]
                        for k in range(m):
                            indices[o + k] = order[buf[k]]
                    else:
                        counts[a] = m
                        if pos + m <= end:
                            for k in range(m):
                                indices[pos + k] = order[buf[k]]
                            rowpos[a] = pos
                            pos += m
                        else:
                            rowpos[a] = -1
                            pos = end + 1     # (no later row of the task fits either)
                            tfail[t] = 1

    return sweep_cells


COUNT, FILL, STAGED = 0, 1, 2   # the modes of the cell sweep
_sweep_cells_2d = _make_sweep_cells(False)
_sweep_cells_3d = _make_sweep_cells(True)
_NONE_I64 = np.empty(0, dtype=np.int64)
_NONE_I8 = np.empty(0, dtype=np.int8)


# (17 arguments: the kernel's, passed through to the variant of the dimension)
def _sweep_cells(xs, L, ncell, sub, r2max, order, start, full_end, n_full, counts, offsets,
                 indices, mode, tasks, tpos=_NONE_I64, rowpos=_NONE_I64, tfail=_NONE_I8):
    """:func:`_make_sweep_cells`'s variant for the dimension of ``ncell``."""
    f = _sweep_cells_3d if ncell.shape[0] == 3 else _sweep_cells_2d
    f(xs, L, ncell, sub, r2max, order, start, full_end, n_full, counts, offsets, indices,
      mode, tasks, tpos, rowpos, tfail)


@njit(cache=True, parallel=True)
def _staging_spans(order, start, tasks, prev_counts, out):
    """Each task's span of the staging buffer (out[t + 1] − out[t] after the caller's
    prefix sum): what its particles' rows held in the list being replaced, an eighth more,
    and 2 a row. A particle moves by less than half the Verlet skin between two builds, so
    a row changes by a few neighbours; a task whose rows outgrow its span is filled again
    (:func:`find_neighbors`)."""
    for t in prange(tasks.shape[0] - 1):
        s = 0
        for p in range(start[tasks[t]], start[tasks[t + 1]]):
            c = prev_counts[order[p] + 1] - prev_counts[order[p]]
            s += c + c // 8 + 2
        out[t + 1] = s


@njit(cache=True, parallel=True)
def _copy_staged(stage, rowpos, offsets, indices):
    """The staged rows (rowpos[a] ≥ 0) to their places in the compressed rows."""
    for a in prange(rowpos.shape[0]):
        q = rowpos[a]
        if q >= 0:
            o = offsets[a]
            for k in range(offsets[a + 1] - o):
                indices[o + k] = stage[q + k]


def find_neighbors(x: np.ndarray, radius: float, box=None,
                   reuse: NeighborList | None = None,
                   n_full: int | None = None) -> NeighborList:
    """All pairs closer than ``radius`` (self pairs included) as a :class:`NeighborList`.

    x (N, d) positions, d ≤ 3, periodic coordinates already in [0, L) (see :func:`wrap`).
    ``reuse``: a list that is no longer needed (the one this search replaces); its arrays
    are overwritten and returned as the new list's where they are large enough. Writing
    over memory the last sweeps have just read keeps it in cache, which is faster than
    writing into fresh arrays (see docs/performance.md). A list of the same particles
    (and ``n_full``) is rebuilt in one pass over the candidates instead of two: each range
    of cells stages its rows in a span sized from the old list's rows, and the rows are
    then copied into place (the list is the same, entry for entry).
    ``n_full``: rows a ≥ n_full list only their neighbours b < n_full (each in the order
    of the full row): the solver's wall particles, after the fluid, need their fluid
    neighbours alone, and in a tank most pairs are wall–wall ones. Default: every row full.
    """
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != 2 or not 1 <= x.shape[1] <= 3:
        raise ValueError(f"positions must have shape (N, d) with d in 1..3, got {x.shape}")
    n, d = x.shape
    if not radius > 0:
        raise ValueError(f"search radius must be positive, got {radius!r}")
    n_full = n if n_full is None else min(max(int(n_full), 0), n)
    L = periodic_lengths(box, d)
    lo, cell, ncell = _grid(x, radius, L, _SUB)
    order, start = _counting_sort(_bin(x, lo, cell, ncell), int(np.prod(ncell)))
    full_end = start[1:] if n_full == n else _full_ends(order, start, n_full)
    xs = _sorted_coords(x, order)
    r2 = float(radius) ** 2
    tasks = _cell_tasks(start, full_end)
    args = (xs, L, ncell, _SUB, r2, order, start, full_end, n_full)
    same = (reuse is not None and reuse.offsets.shape == (n + 1,)
            and reuse.n_full == n_full)
    offsets = reuse.offsets if same else np.empty(n + 1, dtype=np.int64)
    scratch = None
    if same:                      # one pass: stage, then copy into place
        tpos = np.zeros(tasks.shape[0], dtype=np.int64)
        _staging_spans(order, start, tasks, reuse.offsets, tpos)
        np.cumsum(tpos, out=tpos)
        scratch = reuse.scratch
        if scratch is None or scratch.shape[0] < tpos[-1]:
            scratch = np.empty(int(tpos[-1]) + int(tpos[-1]) // 20 + 16, dtype=np.int32)
        rowpos = np.empty(n, dtype=np.int64)
        tfail = np.zeros(tasks.shape[0] - 1, dtype=np.int8)
        _sweep_cells(*args, offsets[1:], _NONE_I64, scratch, STAGED, tasks, tpos, rowpos,
                     tfail)
    else:                         # two passes: count, then fill
        _sweep_cells(*args, offsets[1:], _NONE_I64, np.empty(0, np.int32), COUNT, tasks)
    offsets[0] = 0
    np.cumsum(offsets[1:], out=offsets[1:])
    n_pairs = int(offsets[-1])
    indices = reuse_indices(None if reuse is None else reuse.indices, n_pairs, np.int32)
    if same:
        _copy_staged(scratch, rowpos, offsets, indices)
        for t in np.flatnonzero(tfail):          # the tasks whose rows outgrew their span
            _sweep_cells(*args, _NONE_I64, offsets, indices, FILL, tasks[t:t + 2])
    else:
        _sweep_cells(*args, _NONE_I64, offsets, indices, FILL, tasks)
    return NeighborList(offsets=offsets, indices=indices, radius=float(radius), box=L,
                        n_full=n_full, scratch=scratch)


def reuse_indices(old: np.ndarray | None, n: int, dtype) -> np.ndarray:
    """An index array of length n for a list being rebuilt: a view of ``old``'s buffer (the
    list it replaces) where that holds n of ``dtype``, else a new buffer with room for 5 %
    more, so that the next rebuilds can reuse it."""
    if old is not None:
        buf = old if old.base is None else old.base
        if buf.dtype == dtype and buf.ndim == 1 and buf.shape[0] >= n:
            return buf[:n]
    return np.empty(n + n // 20 + 16, dtype=dtype)[:n]


def cell_order(x: np.ndarray, radius: float, box=None) -> np.ndarray:
    """The permutation (int64, N) that lists particles cell by cell, in the cells of
    :func:`find_neighbors` for this radius (row-major over the cells; within a cell, by
    index: a stable counting sort). Particles stored in this order have their neighbours
    close in memory, which keeps the sweeps' gathers in cache once a flow has stirred
    them (see :meth:`~sphsim.state.ParticleState.reorder_fluid`)."""
    x = np.ascontiguousarray(x, dtype=float)
    L = periodic_lengths(box, x.shape[1])
    lo, cell, ncell = _grid(x, radius, L, _SUB)
    order, _ = _counting_sort(_bin(x, lo, cell, ncell), int(np.prod(ncell)))
    return order.astype(np.int64)
