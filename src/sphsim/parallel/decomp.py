"""Domain decomposition: contiguous pieces of a Morton (Z-order) curve through a grid of cells.

The decomposition grid is fixed for a run: cells of side ≥ the search radius (kernel
support + Verlet skin) with a relative margin of 1e-9 (far above the rounding of binning a
coordinate), anchored at the origin on periodic axes (floor(L / side) cells there) and at the
set-up's lower bound, one cell out, on open axes, where a particle beyond the grid is
clamped into the edge cell. Any two particles closer than the search radius then lie in the
same or adjacent cells along every axis (clamping keeps that), so the particles a rank needs
as halo are exactly those in the 3^d cells around its own — a halo one cell (≥ the search
radius) wide.

Each cell has a Morton key (its coordinates' bits interleaved); rank r owns the cells with
keys in [cuts[r], cuts[r+1]). :meth:`Decomposition.balance` places the cuts at the
particle-count quantiles of a key histogram summed over all ranks (at most
max(4096, 64 P) bins: keys are coarsened by a shift), so each rank holds about N/P
particles (fluid and wall alike: a wall particle costs a row of the wall-state sweep).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["Decomposition"]


@njit(cache=True)
def _cell_coords(x, lo, side, ncell, periodic):
    """Integer cell coordinates (N, d) of positions x, clamped into the grid."""
    n, d = x.shape
    out = np.empty((n, d), dtype=np.int64)
    for a in range(n):
        for k in range(d):
            v = (x[a, k] - lo[k]) / side[k]
            if not v >= 0.0:        # (also NaN: the health check reports it)
                i = 0
            elif v >= ncell[k]:
                i = ncell[k] - 1 if not periodic[k] else int(v) % ncell[k]
            else:
                i = int(v)
            out[a, k] = i
    return out


@njit(cache=True)
def _key1(c, bits):
    """The Morton key of one cell's coordinates c (d,), ``bits`` bits per axis."""
    d = c.shape[0]
    k = 0
    for b in range(bits - 1, -1, -1):
        for j in range(d):
            k = (k << 1) | ((c[j] >> b) & 1)
    return k


@njit(cache=True)
def _owner1(k, cuts):
    """The rank r whose key range [cuts[r], cuts[r+1]) holds key k (binary search)."""
    lo = 0
    hi = cuts.shape[0] - 2
    while lo < hi:      # the last r with cuts[r] <= k
        mid = (lo + hi + 1) // 2
        if cuts[mid] <= k:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(cache=True)
def _morton(c, bits):
    """Morton keys (N,) of cell coordinates c (N, d)."""
    n = c.shape[0]
    key = np.empty(n, dtype=np.int64)
    for a in range(n):
        key[a] = _key1(c[a], bits)
    return key


@njit(cache=True)
def _owner(key, cuts):
    """The owning rank of each key (N,)."""
    out = np.empty(key.shape[0], dtype=np.int64)
    for a in range(key.shape[0]):
        out[a] = _owner1(key[a], cuts)
    return out


@njit(cache=True)
def _halo_pairs(c, ncell, periodic, cuts, bits, me):
    """(rank, row) pairs: for each row a with cell coordinates c[a], every other rank owning
    one of the 3^d cells around a's (a row listed once per rank), rows in increasing order."""
    n, d = c.shape
    nst = 3 ** d
    ranks = np.empty(n * 4 + 16, dtype=np.int64)
    rows = np.empty(n * 4 + 16, dtype=np.int64)
    m = 0
    nb = np.empty(d, dtype=np.int64)
    seen = np.empty(nst, dtype=np.int64)
    for a in range(n):
        ns = 0
        for s in range(nst):
            t = s
            ok = True
            for k in range(d):
                j = c[a, k] + t % 3 - 1
                t //= 3
                if j < 0 or j >= ncell[k]:
                    if periodic[k]:
                        j = (j + ncell[k]) % ncell[k]
                    else:
                        ok = False
                nb[k] = j
            if not ok:
                continue
            r = _owner1(_key1(nb, bits), cuts)
            if r == me:
                continue
            dup = False
            for q in range(ns):
                if seen[q] == r:
                    dup = True
                    break
            if dup:
                continue
            seen[ns] = r
            ns += 1
            if m == ranks.shape[0]:
                ranks = np.concatenate((ranks, np.empty(m, dtype=np.int64)))
                rows = np.concatenate((rows, np.empty(m, dtype=np.int64)))
            ranks[m] = r
            rows[m] = a
            m += 1
    return ranks[:m], rows[:m]


@njit(cache=True)
def _expand(cranks, cells, perm, starts):
    """(rank, particle) pairs from (rank, cell) pairs: cell u's particles are
    perm[starts[u]:starts[u+1]]."""
    n = 0
    for k in range(cells.shape[0]):
        n += starts[cells[k] + 1] - starts[cells[k]]
    ranks = np.empty(n, dtype=np.int64)
    rows = np.empty(n, dtype=np.int64)
    m = 0
    for k in range(cells.shape[0]):
        u = cells[k]
        for j in range(starts[u], starts[u + 1]):
            ranks[m] = cranks[k]
            rows[m] = perm[j]
            m += 1
    return ranks, rows


class Decomposition:
    """The fixed cell grid, its Morton keys, and the cuts that assign key ranges to ranks.

    ``bounds`` (lo, hi) (d,): the set-up's particle bounds; ``radius``: the search radius;
    ``box``: periodic lengths (0 = open axis); ``nranks``: the number of ranks."""

    def __init__(self, bounds, radius: float, box: np.ndarray, nranks: int):
        lo, hi = (np.asarray(b, dtype=float) for b in bounds)
        d = lo.shape[0]
        self.periodic = box > 0
        side = np.full(d, float(radius) * (1.0 + 1e-9))
        span = np.where(self.periodic, box, hi - lo + 2.0 * side)
        while True:
            ncell = np.where(self.periodic, np.floor(box / side),
                             np.floor(span / side) + 1).astype(np.int64)
            ncell = np.maximum(ncell, 1)
            if np.prod(ncell.astype(float)) <= 2.0 ** 24:   # (keys and cuts stay small)
                break
            side = side * 2.0
        self.ncell = ncell
        self.side = np.where(self.periodic, box / ncell, side)
        self.lo = np.where(self.periodic, 0.0, lo - side)
        self.bits = max(1, int(np.ceil(np.log2(max(int(ncell.max()), 2)))))
        self.nkeys = 1 << (self.bits * d)
        self.nranks = int(nranks)
        # until balanced: equal key ranges
        self.cuts = np.linspace(0, self.nkeys, self.nranks + 1).astype(np.int64)

    def coords(self, x: np.ndarray) -> np.ndarray:
        return _cell_coords(np.ascontiguousarray(x), self.lo, self.side, self.ncell,
                            self.periodic)

    def keys(self, x: np.ndarray) -> np.ndarray:
        return _morton(self.coords(x), self.bits)

    def owners(self, x: np.ndarray) -> np.ndarray:
        """The rank that owns each position (N,)."""
        return _owner(self.keys(x), self.cuts)

    def halo_pairs(self, x: np.ndarray, me: int):
        """(ranks, rows): the rows of x each other rank needs as halo (see the module
        docstring), by rank, rows ascending. The ranks around each occupied cell are found
        once a cell, then given to its particles."""
        c = self.coords(x)
        if c.shape[0] == 0:
            return np.empty(0, np.int64), np.empty(0, np.int64)
        _, first, inv = np.unique(_morton(c, self.bits), return_index=True,
                                  return_inverse=True)
        cranks, cells = _halo_pairs(c[first], self.ncell, self.periodic, self.cuts,
                                    self.bits, int(me))
        perm = np.argsort(inv, kind="stable")
        starts = np.searchsorted(inv[perm], np.arange(first.shape[0] + 1))
        ranks, rows = _expand(cranks, cells, perm, starts)
        o = np.lexsort((rows, ranks))
        return ranks[o], rows[o]

    def _shift(self) -> int:
        nb = max(4096, 64 * self.nranks)
        total = self.bits * self.ncell.shape[0]
        return max(0, total - int(np.ceil(np.log2(nb))))

    def histogram(self, x: np.ndarray) -> np.ndarray:
        """Particle counts in the coarse key bins (summed over ranks by the caller)."""
        sh = self._shift()
        return np.bincount(self.keys(x) >> sh, minlength=self.nkeys >> sh).astype(np.int64)

    def balance(self, hist: np.ndarray) -> None:
        """Cuts at the count quantiles of the global coarse histogram ``hist``."""
        sh = self._shift()
        csum = np.cumsum(hist)
        total = csum[-1]
        cuts = np.empty(self.nranks + 1, dtype=np.int64)
        cuts[0] = 0
        cuts[-1] = self.nkeys
        for r in range(1, self.nranks):
            b = int(np.searchsorted(csum, r * total / self.nranks, side="left"))
            # (the bin that crosses the quantile goes to whichever side is closer)
            if b < csum.shape[0] and b > 0 and \
                    csum[b] - r * total / self.nranks > r * total / self.nranks - csum[b - 1]:
                b -= 1
            cuts[r] = min(max((b + 1) << sh, cuts[r - 1]), self.nkeys)
        self.cuts = cuts
