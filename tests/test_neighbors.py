"""Neighbour search against brute force: the same ordered pair set, bit for bit.

The reference here is a vectorised O(N²) minimum-image search (blocks of rows), written with
the same floating-point operations as the minimum image of :func:`sphsim.neighbors.min_image`
(x_a − x_b, then ± L where |·| > L/2; r² summed over axes in order), so that even pairs at a
distance within an ulp of the radius are classified identically and the comparison is exact.
"""
import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from sphsim import neighbors as nb
from sphsim.threads import equal_work_ranges

pytestmark = pytest.mark.usefixtures("numba_threads_1")


def brute_keys(x, radius, box):
    """Sorted keys a·N + b of all ordered pairs with |x_a − x_b|_min-image < radius."""
    x = np.asarray(x, dtype=float)
    n, d = x.shape
    L = nb.periodic_lengths(box, d)
    keys = []
    block = max(1, 2_000_000 // max(n, 1))
    for a0 in range(0, n, block):
        xa = x[a0:a0 + block]
        r2 = np.zeros((xa.shape[0], n))
        for k in range(d):
            dx = xa[:, None, k] - x[None, :, k]
            if L[k] > 0:
                dx = np.where(dx > 0.5 * L[k], dx - L[k],
                              np.where(dx < -0.5 * L[k], dx + L[k], dx))
            r2 += dx * dx
        a, b = np.nonzero(r2 < radius * radius)
        keys.append((a + a0).astype(np.int64) * n + b)
    return np.sort(np.concatenate(keys)) if keys else np.zeros(0, np.int64)


def list_keys(nl):
    n = nl.offsets.shape[0] - 1
    a = np.repeat(np.arange(n, dtype=np.int64), np.diff(nl.offsets))
    return np.sort(a * n + nl.indices)


def check_against_brute_force(x, radius, box):
    x = nb.wrap(x, box) if box is not None else np.asarray(x, dtype=float)
    nl = nb.find_neighbors(x, radius, box)
    n = x.shape[0]
    # structure: CSR rows, int64 offsets, int32 indices, one entry per pair (O(N + pairs))
    assert nl.offsets.shape == (n + 1,) and nl.offsets.dtype == np.int64
    assert nl.indices.dtype == np.int32
    assert nl.offsets[0] == 0 and np.all(np.diff(nl.offsets) >= 0)
    assert nl.indices.shape[0] == nl.n_pairs == nl.offsets[-1]
    assert nl.nbytes() == 8 * (n + 1) + 4 * nl.n_pairs
    ref = brute_keys(x, radius, box)
    got = list_keys(nl)
    assert got.shape == ref.shape, f"{got.size} pairs found, brute force has {ref.size}"
    np.testing.assert_array_equal(got, ref)
    # each row lists distinct neighbours, itself included
    for a in range(0, n, max(1, n // 50)):
        row = nl.indices[nl.offsets[a]:nl.offsets[a + 1]]
        assert a in row
        assert np.unique(row).size == row.size
    return nl


def blobs(rng, n, d, centres, sigma, L):
    """A third of the points in tight Gaussian clusters, the rest uniform: dense cells beside
    sparse and empty ones."""
    c = rng.random((centres, d)) * L
    m = n // 3
    x = c[rng.integers(0, centres, m)] + rng.normal(scale=sigma, size=(m, d))
    return np.vstack([x, rng.random((n - m, d)) * L])


CASES_OPEN_PERIODIC = [
    # (dim, box as fraction of the unit domain: 0 = open axis)
    (2, None), (2, (1.0, 1.0)), (2, (1.0, 0.0)), (2, (0.0, 1.0)),
    (3, None), (3, (1.0, 1.0, 1.0)), (3, (1.0, 0.0, 1.0)), (3, (0.0, 0.0, 1.0)),
]


@pytest.mark.parametrize("dim,box", CASES_OPEN_PERIODIC)
@pytest.mark.parametrize("seed", [0, 1])
def test_uniform_random(dim, box, seed):
    rng = np.random.default_rng(seed)
    n = 3000 if dim == 2 else 2000
    radius = 0.05 if dim == 2 else 0.12   # ~24 and ~14 neighbours per particle
    x = rng.random((n, dim))
    nl = check_against_brute_force(x, radius, box)
    assert nl.n_pairs > 10 * n


@pytest.mark.parametrize("dim,box", CASES_OPEN_PERIODIC)
def test_clustered(dim, box):
    rng = np.random.default_rng(7)
    n = 2500 if dim == 2 else 2000
    L = 1.0
    x = blobs(rng, n, dim, centres=5, sigma=0.02, L=L)
    if box is None:
        x = np.vstack([x, [[3.0] * dim]])  # one far outlier: many empty cells
    radius = 0.03 if dim == 2 else 0.06
    b = None if box is None else np.asarray(box) * L
    nl = check_against_brute_force(x, radius, b)
    counts = nl.counts()
    assert counts.max() > 5 * np.median(counts)  # really clustered: dense and sparse cells


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("cells", [2.0, 2.3, 2.999, 3.0, 3.5])
def test_narrow_periodic_boxes(dim, cells):
    # box lengths of 2 … 3.5 radii: two or three cells per periodic axis, where one neighbour
    # cell is reached both directly and through the wrap
    rng = np.random.default_rng(int(cells * 1000) + dim)
    radius = 0.1
    for trial in range(3):
        L = np.full(dim, cells * radius)
        if trial == 1 and dim > 1:
            L[0] = 0.0                      # one open axis beside the narrow periodic ones
        if trial == 2:
            L[-1] = rng.uniform(2.0, 3.5) * radius
        n = {1: 60, 2: 400, 3: 800}[dim]
        x = rng.random((n, dim)) * np.where(L > 0, L, 5 * radius)
        check_against_brute_force(x, radius, L)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_one_cell_thick_open_slab(axis):
    rng = np.random.default_rng(axis)
    radius = 0.1
    x = rng.random((1500, 3))
    x[:, axis] *= 0.6 * radius      # the whole slab fits in one layer of cells
    check_against_brute_force(x, radius, None)
    box = np.array([1.0, 1.0, 1.0])
    box[axis] = 0.0                 # periodic in the plane, open across the slab
    check_against_brute_force(x, radius, box)


def test_self_pair_and_isolated_particles():
    x = np.array([[0.0, 0.0], [10.0, 0.0], [10.05, 0.0], [0.0, 10.0]])
    nl = nb.find_neighbors(x, 0.1)
    rows = [sorted(nl.indices[nl.offsets[a]:nl.offsets[a + 1]].tolist()) for a in range(4)]
    assert rows == [[0], [1, 2], [1, 2], [3]]


def test_coincident_points():
    x = np.zeros((5, 2))
    nl = nb.find_neighbors(x, 0.1)
    assert nl.n_pairs == 25


def test_radius_and_box_validation():
    x = np.random.default_rng(0).random((20, 2))
    with pytest.raises(ValueError, match="shorter than twice the search radius"):
        nb.find_neighbors(x, 0.3, (0.59, 1.0))
    with pytest.raises(ValueError, match="shorter than twice the search radius"):
        nb.find_neighbors(x, 0.3, (0.0, 0.5))      # one short periodic axis is enough
    nb.find_neighbors(x * 0.6, 0.3, (0.6, 0.0))     # exactly twice is allowed
    with pytest.raises(ValueError, match="search radius must be positive"):
        nb.find_neighbors(x, 0.0)
    with pytest.raises(ValueError, match="box has 3 lengths"):
        nb.find_neighbors(x, 0.1, (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match=r"shape \(N, d\)"):
        nb.find_neighbors(x[:, 0], 0.1)


def test_box_conventions():
    # 0, negative and inf all mark open axes; a scalar box is broadcast to every axis
    np.testing.assert_array_equal(nb.periodic_lengths((2.0, 0.0, np.inf), 3), [2.0, 0.0, 0.0])
    np.testing.assert_array_equal(nb.periodic_lengths(-1.0, 2), [0.0, 0.0])
    np.testing.assert_array_equal(nb.periodic_lengths(3.0, 2), [3.0, 3.0])
    np.testing.assert_array_equal(nb.periodic_lengths(None, 3), [0.0, 0.0, 0.0])
    x = np.array([[-0.25, 1.5], [1.0, 0.999]])
    np.testing.assert_allclose(nb.wrap(x, (1.0, 0.0)), [[0.75, 1.5], [0.0, 0.999]])
    assert nb.min_image(0.7, 1.0) == pytest.approx(-0.3)
    assert nb.min_image(-0.7, 1.0) == pytest.approx(0.3)
    assert nb.min_image(0.7, 0.0) == 0.7


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_deterministic():
    # two calls on 2 threads: the same rows in the same order
    rng = np.random.default_rng(3)
    x = rng.random((4000, 2))
    numba.set_num_threads(2)
    try:
        a = nb.find_neighbors(x, 0.03, (1.0, 1.0))
        b = nb.find_neighbors(x, 0.03, (1.0, 1.0))
    finally:
        numba.set_num_threads(1)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_array_equal(a.indices, b.indices)   # same order in every row


coord = st.floats(0.0, 1.0, allow_nan=False, width=64, exclude_max=True)


@settings(max_examples=60, deadline=None)
@given(dim=st.integers(1, 3), n=st.integers(1, 40), data=st.data(),
       radius=st.sampled_from([0.05, 0.1, 0.2, 0.25, 0.3, 0.5]),
       periodic=st.lists(st.booleans(), min_size=3, max_size=3))
def test_hypothesis_small_sets(dim, n, data, radius, periodic):
    # simple values (0, 0.5, repeated points, points on cell faces) are what hypothesis tries
    # first: ties at exactly the radius must come out as in the reference
    x = data.draw(hnp.arrays(np.float64, (n, dim), elements=coord))
    box = np.where(np.array(periodic[:dim]) & (radius <= 0.5), 1.0, 0.0)
    check_against_brute_force(x, radius, box)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_thread_count_does_not_change_the_list():
    rng = np.random.default_rng(11)
    x = blobs(rng, 20000, 2, centres=4, sigma=0.05, L=1.0) % 1.0
    lists = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            lists.append(nb.find_neighbors(x, 0.01, (1.0, 1.0)))
    finally:
        numba.set_num_threads(1)
    np.testing.assert_array_equal(lists[0].offsets, lists[1].offsets)
    np.testing.assert_array_equal(lists[0].indices, lists[1].indices)


def test_far_flung_and_non_finite_positions():
    """A cloud spread over 1e12 (what a blow-up does inside a step) is searched with wider
    cells instead of a grid that does not fit in memory, and gives the brute-force pairs;
    inf and NaN positions do not stop the search (the run's health check reports them)."""
    rng = np.random.default_rng(3)
    x = np.vstack([rng.random((50, 2)), [[1e12, -1e12], [1e12 + 0.05, -1e12]]])
    nl = nb.find_neighbors(x, 0.2)
    got = {(a, int(b)) for a in range(len(x))
           for b in nl.indices[nl.offsets[a]:nl.offsets[a + 1]]}
    np.testing.assert_array_equal(list_keys(nl), brute_keys(x, 0.2, None))
    assert (50, 51) in got
    for bad in (np.inf, np.nan):
        y = x.copy()
        y[3] = bad
        nl = nb.find_neighbors(y, 0.2)
        assert nl.offsets[-1] >= len(y) - 1   # every finite particle still finds itself


@pytest.mark.parametrize("n", [1, 2, 7, 64])
def test_equal_work_ranges_cover_the_rows_in_order_with_equal_work(n):
    """Contiguous ranges of rows lo … hi − 1 in order, each within one row's work of the
    mean (a row's work: its entries plus one), however uneven the rows."""
    rng = np.random.default_rng(n)
    counts = rng.integers(0, 40, size=500) * (rng.random(500) < 0.3)   # mostly empty rows
    offsets = np.concatenate([[0], np.cumsum(counts)])
    lo, hi = 120, 500
    b = equal_work_ranges(offsets, lo, hi, n)
    assert b.shape == (n + 1,) and b[0] == lo and b[-1] == hi and np.all(np.diff(b) >= 0)
    work = np.concatenate([[0], np.cumsum(counts[lo:hi] + 1)])
    per = work[b[1:] - lo] - work[b[:-1] - lo]
    assert per.sum() == work[-1]
    assert np.abs(per - work[-1] / n).max() <= counts[lo:hi].max() + 1
    assert np.array_equal(equal_work_ranges(offsets, 7, 7, n), np.full(n + 1, 7))


@pytest.mark.parametrize("dim,box", [(2, None), (3, 1.0)])
def test_rows_past_n_full_list_their_neighbours_below_it_in_the_full_rows_order(dim, box):
    """With n_full: rows < n_full as without it, rows ≥ n_full their full row's entries
    below n_full, in that row's order; on 1 and 2 threads alike."""
    rng = np.random.default_rng(dim)
    x = rng.random((900, dim))
    full = nb.find_neighbors(x, 0.12, box)
    for n_full in (0, 313, 900):
        part = nb.find_neighbors(x, 0.12, box, n_full=n_full)
        for a in range(len(x)):
            row = full.indices[full.offsets[a]:full.offsets[a + 1]]
            want = row if a < n_full else row[row < n_full]
            np.testing.assert_array_equal(part.indices[part.offsets[a]:part.offsets[a + 1]],
                                          want)


@pytest.mark.parametrize("dim,box", [(2, None), (2, (1.0, 1.0)), (3, None), (3, (1.0, 0.0, 1.0))])
@pytest.mark.parametrize("n_full", [None, 700])
@pytest.mark.parametrize("threads", [1, 2])
def test_a_rebuild_over_the_list_it_replaces_is_the_fresh_list_entry_for_entry(dim, box, n_full,
                                                                               threads):
    """The one-pass rebuild (rows staged in spans sized from the old list, then copied into
    place) gives the two-pass list of the same positions exactly: after small moves, and
    after a compression that makes rows outgrow their spans (the tasks filled again),
    which is checked to happen."""
    rng = np.random.default_rng(dim + (n_full or 0))
    n = 2000 if dim == 2 else 1500
    radius = 0.05 if dim == 2 else 0.12
    x = rng.random((n, dim))
    x = nb.wrap(x, box) if box is not None else x
    fills = []
    sweep = nb._sweep_cells

    def counted(*a, **k):
        fills.append(a[12])
        return sweep(*a, **k)

    numba.set_num_threads(threads)
    try:
        old = nb.find_neighbors(x, radius, box, n_full=n_full)
        for move in ("small", "compressed"):
            if move == "small":
                y = x + rng.normal(scale=0.02 * radius, size=x.shape)
            else:
                y = 0.5 + 0.7 * (x - 0.5)
            y = nb.wrap(y, box) if box is not None else y
            fresh = nb.find_neighbors(y, radius, box, n_full=n_full)
            fills.clear()
            nb._sweep_cells = counted
            try:
                got = nb.find_neighbors(y, radius, box, reuse=old, n_full=n_full)
            finally:
                nb._sweep_cells = sweep
            assert fills[0] == nb.STAGED and nb.COUNT not in fills
            assert (nb.FILL in fills) == (move == "compressed")
            np.testing.assert_array_equal(got.offsets, fresh.offsets)
            np.testing.assert_array_equal(got.indices, fresh.indices)
            assert got.scratch is not None
            old = got
    finally:
        numba.set_num_threads(1)
