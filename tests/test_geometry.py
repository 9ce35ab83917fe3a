"""sphsim.geometry: exact measures and distances, lattice fills against their exact areas
and volumes, wall layers against sphsim.walls, STL input.

Count bounds. A lattice point at a cell centre stands for its cell (volume dx^d). Each
cell whose centre lies in a region A lies in the parallel body A ⊕ w, w = √d dx/2 the
cell's half-diagonal, and every point of the inner parallel body A ⊖ w lies in a cell whose
centre is in A; the cells are disjoint, so |A ⊖ w| ≤ N dx^d ≤ |A ⊕ w|: an error of at most
(perimeter or surface area) × w + O(w²). Each test computes both sides for its shape.
"""
import math
import struct
import sys

import numpy as np
import pytest

from sphsim.cases import lattice
from sphsim.config import ConfigError
from sphsim.geometry import (Box, Circle, Cylinder, ExtrudedPolygon, HalfSpace, Mesh,
                             Polygon, Sphere, fill, layers_thickness, monte_carlo_measure,
                             solid_particles)
from sphsim.geometry.mesh import mesh_query_numpy
from sphsim.state import Kind
from sphsim.walls import box_wall_geometry, box_walls, layers_for

RNG = np.random.default_rng(20261217)


def half_diag(dx, d):
    return math.sqrt(d) * dx / 2


def assert_count_bound(n, dx, d, inner, outer):
    assert inner <= n * dx ** d <= outer, (inner, n * dx ** d, outer)


# --- shapes, test geometry -------------------------------------------------------------

def icosphere(levels):
    """A unit icosphere (vertices on the unit sphere), faces outward."""
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(levels):
        mid = {}

        def m(i, j):
            k = (min(i, j), max(i, j))
            if k not in mid:
                p = v[i] + v[j]
                v.append(p / np.linalg.norm(p))
                mid[k] = len(v) - 1
            return mid[k]
        f = [g for a, b, c in f for g in ([a, m(a, b), m(c, a)], [b, m(b, c), m(a, b)],
                                          [c, m(c, a), m(b, c)], [m(a, b), m(b, c), m(c, a)])]
    return np.array(v), np.array(f)


def cube_mesh(lo, hi):
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                  for z in (lo[2], hi[2])], float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return v, np.array([t for a, b, c, d in quads for t in ([a, b, c], [a, c, d])])


def write_stl(path, v, f, *, binary):
    tri = v[f].astype(np.float32)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if binary:
        with open(path, "wb") as fh:
            fh.write(b"binary test mesh".ljust(80, b" ") + struct.pack("<I", len(tri)))
            for nn, t in zip(n, tri):
                fh.write(struct.pack("<12fH", *nn, *t.ravel(), 0))
    else:
        with open(path, "w") as fh:
            fh.write("solid test\n")
            for nn, t in zip(n, tri):
                fh.write(f"facet normal {nn[0]:e} {nn[1]:e} {nn[2]:e}\n outer loop\n")
                for p in t:
                    fh.write(f"  vertex {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")
                fh.write(" endloop\nendfacet\n")
            fh.write("endsolid test\n")


def polygon_bounds(poly, w, h=None):
    """Lower and upper bounds of |P ⊖ w|, |P ⊕ w| for a polygon (times an extrusion h):
    P ⊕ w ⊂ P ∪ (a w-wide rectangle on each edge) ∪ (a disc at each vertex), and
    likewise inward."""
    p = float(np.sum(np.linalg.norm(np.roll(poly.vertices, -1, 0) - poly.vertices, axis=1)))
    e = poly.vertices.shape[0]
    band = p * w + e * math.pi * w * w
    lo, hi = poly.measure() - band, poly.measure() + band
    if h is not None:
        lo, hi = lo * (h - 2 * w), hi * (h + 2 * w)
    return lo, hi


L_SHAPE = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]


# --- measures ----------------------------------------------------------------------------

def test_exact_measures():
    assert Box([0, 0], [2, 3]).measure() == 6.0
    assert Box([0, 0, 0], [2, 3, 0.5]).measure() == 3.0
    assert math.isclose(Circle([1, 2], 0.5).measure(), math.pi * 0.25, rel_tol=1e-15)
    assert math.isclose(Sphere([0, 0, 1], 2.0).measure(), 32 * math.pi / 3, rel_tol=1e-15)
    assert math.isclose(Cylinder([0, 0, 0], [1, 2, 2], 0.5).measure(), math.pi * 0.25 * 3,
                        rel_tol=1e-15)
    assert Polygon(L_SHAPE).measure() == 3.0
    assert Polygon(L_SHAPE[::-1]).measure() == 3.0             # either orientation
    assert Polygon([[0, 0], [4, 0], [1, 3]]).measure() == 6.0  # ½ b h
    assert ExtrudedPolygon(L_SHAPE, -1, 1.5).measure() == 7.5
    assert HalfSpace([0, 0], [0, 1]).measure() == math.inf
    assert (Box([0, 0], [1, 1]) - Circle([0.5, 0.5], 0.2)).measure() is None


def test_mesh_volumes():
    v, f = cube_mesh([0, 0, 0], [1, 2, 3])
    assert Mesh(v, f).measure() == pytest.approx(6.0, rel=1e-15)
    assert Mesh(v, f[:, ::-1]).measure() == pytest.approx(6.0, rel=1e-15)  # turned outward
    v, f = icosphere(3)
    m = Mesh(v, f)
    # inscribed in the unit sphere; holds the sphere of radius r_in (its nearest face)
    r_in = np.min(np.abs(np.einsum("ij,ij->i", m.triangles[:, 0], np.cross(
        m.triangles[:, 1] - m.triangles[:, 0], m.triangles[:, 2] - m.triangles[:, 0])))
        / np.linalg.norm(np.cross(m.triangles[:, 1] - m.triangles[:, 0],
                                  m.triangles[:, 2] - m.triangles[:, 0]), axis=1))
    assert 4 / 3 * math.pi * r_in ** 3 < m.measure() < 4 / 3 * math.pi


def test_monte_carlo_measure_of_a_box_with_a_hole():
    shape = Box([0, 0], [2, 1]) - Circle([1, 0.5], 0.3)
    est, err = monte_carlo_measure(shape, 400_000, seed=1)
    assert abs(est - (2 - math.pi * 0.09)) < 5 * err
    assert 0 < err < 0.01


# --- distances and normals ---------------------------------------------------------------

def test_box_sdf_exact():
    b = Box([0, 0, 0], [1, 2, 3])
    pts = np.array([[0.5, 1, 1.5], [0.1, 1, 1.5], [2, 1, 1.5], [2, 3, 1.5], [2, 3, 5],
                    [-1, -1, -1], [0.5, 1.9, 0.2]])
    exact = [-0.5, -0.1, 1.0, math.sqrt(2), math.sqrt(6), math.sqrt(3), -0.1]
    np.testing.assert_allclose(b.sdf(pts), exact, rtol=0, atol=1e-15)
    x = RNG.uniform(-1, 4, (500, 3))
    v, f = cube_mesh(b.lo, b.hi)
    np.testing.assert_allclose(Mesh(v, f).sdf(x), b.sdf(x), rtol=0, atol=1e-14)
    b2 = Box([0, 0], [1, 2])
    rect = Polygon([[0, 0], [1, 0], [1, 2], [0, 2]])
    np.testing.assert_allclose(rect.sdf(x[:, :2]), b2.sdf(x[:, :2]), rtol=0, atol=1e-14)


def test_circle_sphere_halfspace_sdf_exact():
    x2 = RNG.uniform(-2, 2, (300, 2))
    c = Circle([0.3, -0.2], 0.7)
    np.testing.assert_allclose(c.sdf(x2), np.hypot(x2[:, 0] - 0.3, x2[:, 1] + 0.2) - 0.7,
                               rtol=0, atol=1e-15)
    x3 = RNG.uniform(-2, 2, (300, 3))
    s = Sphere([0.1, 0.2, 0.3], 1.1)
    np.testing.assert_allclose(s.sdf(x3), np.linalg.norm(x3 - [0.1, 0.2, 0.3], axis=1) - 1.1,
                               rtol=0, atol=1e-15)
    h = HalfSpace([1, 1, 1], [0, 3, 4])                        # normal need not be unit
    np.testing.assert_allclose(h.sdf(x3), (3 * (x3[:, 1] - 1) + 4 * (x3[:, 2] - 1)) / 5,
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(h.normal(x3), np.tile([0, 0.6, 0.8], (300, 1)), atol=1e-15)


def test_cylinder_sdf_exact():
    axis = np.array([1.0, 2.0, 2.0]) / 3
    p0 = np.array([0.5, -0.5, 0.2])
    cyl = Cylinder(p0, p0 + 3 * axis, 0.5)
    e1 = np.cross(axis, [1, 0, 0])
    e1 /= np.linalg.norm(e1)
    # points at axial position t, radial distance r: distances known in closed form
    cases = [(1.5, 0.2, -0.3), (1.5, 0.9, 0.4), (-0.4, 0.1, 0.4), (3.3, 0.45, 0.3),
             (2.9, 0.45, -0.05),
             (3.3, 0.9, math.hypot(0.3, 0.4)), (-0.3, 0.9, math.hypot(0.3, 0.4)),
             (0.1, 0.2, -0.1), (2.95, 0.2, -0.05)]
    x = np.array([p0 + t * axis + r * e1 for t, r, _ in cases])
    np.testing.assert_allclose(cyl.sdf(x), [d for *_, d in cases], rtol=0, atol=1e-14)


def test_polygon_sdf_against_sampled_boundary():
    poly = Polygon(L_SHAPE[::-1])
    from matplotlib.path import Path
    x = RNG.uniform(-0.5, 2.5, (300, 2))
    s = np.linspace(0, 1, 1001)[:-1]
    a, b = poly.vertices, np.roll(poly.vertices, -1, 0)
    boundary = (a[:, None] + s[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
    sampled = np.min(np.linalg.norm(x[:, None] - boundary[None], axis=2), axis=1)
    step = np.max(np.linalg.norm(b - a, axis=1)) / 1000       # sampling spacing
    d = poly.sdf(x)
    assert np.all(np.abs(d) <= sampled + 1e-15) and np.all(sampled - np.abs(d) <= step / 2)
    inside = Path(poly.vertices).contains_points(x)
    assert np.array_equal(d < 0, inside)
    np.testing.assert_allclose(Polygon(L_SHAPE).sdf(x), d, rtol=0, atol=1e-15)


def test_polygon_rejects_crossing_edges():
    with pytest.raises(ConfigError, match="cross"):
        Polygon([[0, 0], [2, 0], [0, 1], [2, 2]])
    with pytest.raises(ConfigError, match="cross"):
        Polygon([[0, 0], [3, 0], [0, 1], [1, 2]])


def _central_gradient(shape, x, h=1e-6):
    g = np.empty_like(x)
    for k in range(x.shape[1]):
        e = np.zeros(x.shape[1])
        e[k] = h
        g[:, k] = (shape.sdf(x + e) - shape.sdf(x - e)) / (2 * h)
    return g


SHAPES = {
    "box2": Box([0, 0], [1, 2]), "circle": Circle([0, 0], 0.8),
    "polygon": Polygon(L_SHAPE), "box-hole": Box([-1, -1], [1.5, 1.5]) - Circle([0, 0], 0.5),
    "box3": Box([0, 0, 0], [1, 1, 2]), "sphere": Sphere([0, 0, 0], 0.9),
    "cylinder": Cylinder([0, 0, -1], [0.5, 0, 1], 0.6),
    "extruded": ExtrudedPolygon(L_SHAPE, 0, 1),
    "union": Sphere([0, 0, 0], 0.7) | Box([0, 0, 0], [1, 1, 1]),
    "intersection": Sphere([0, 0, 0], 1) & HalfSpace([0, 0, 0.2], [1, 1, 1]),
}


@pytest.mark.parametrize("name", SHAPES)
def test_normals_are_the_unit_gradient(name):
    shape = SHAPES[name]
    x = RNG.uniform(-1.5, 2.5, (400, shape.dim))
    n = shape.normal(x)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-14)
    g = _central_gradient(shape, x)
    smooth = np.all(np.abs(_central_gradient(shape, x, 2e-6) - g) < 1e-6, axis=1)
    assert smooth.mean() > 0.9                                 # medial-axis points are few
    np.testing.assert_allclose(n[smooth], g[smooth], rtol=0, atol=1e-6)


def test_analytic_normals():
    x = RNG.normal(size=(200, 3))
    np.testing.assert_allclose(Sphere([0, 0, 0], 1).normal(x),
                               x / np.linalg.norm(x, axis=1)[:, None], atol=1e-15)
    np.testing.assert_allclose(Circle([0, 0], 1).normal(x[:, :2]),
                               x[:, :2] / np.linalg.norm(x[:, :2], axis=1)[:, None], atol=1e-15)
    b = Box([0, 0, 0], [1, 1, 1])
    near = np.array([[0.5, 0.5, 0.02], [0.5, 0.5, 1.03], [0.97, 0.4, 0.6], [-0.1, 0.4, 0.6]])
    np.testing.assert_array_equal(b.normal(near), [[0, 0, -1], [0, 0, 1], [1, 0, 0],
                                                   [-1, 0, 0]])


# --- particles ----------------------------------------------------------------------------

@pytest.mark.parametrize("lo,hi,dx", [([0, 0], [1, 2], 0.05), ([-0.3, 0.1], [1.1, 0.77], 0.037),
                                      ([0, 0, 0], [1, 0.5, 0.3], 0.05)])
def test_fill_box_is_cases_lattice(lo, hi, dx):
    np.testing.assert_array_equal(fill(Box(lo, hi), dx), lattice(lo, hi, dx))


def test_fill_counts_2d():
    dx = 0.01
    w = half_diag(dx, 2)
    r = 0.7
    assert_count_bound(len(fill(Circle([0.1, 0.2], r), dx)), dx, 2,
                       math.pi * (r - w) ** 2, math.pi * (r + w) ** 2)
    poly = Polygon(L_SHAPE)
    assert_count_bound(len(fill(poly, dx, origin=[0.003, 0.007])), dx, 2,
                       *polygon_bounds(poly, w))
    W, H, r = 2.0, 1.0, 0.3
    holed = Box([0, 0], [W, H]) - Circle([1, 0.5], r)
    x = fill(holed, dx)
    assert np.all(np.hypot(x[:, 0] - 1, x[:, 1] - 0.5) > r)
    assert_count_bound(len(x), dx, 2, (W - 2 * w) * (H - 2 * w) - math.pi * (r + w) ** 2,
                       (W + 2 * w) * (H + 2 * w) - math.pi * (r - w) ** 2)
    two = Circle([0, 0], 0.5) | Circle([2, 0], 0.5)                # disjoint: areas add
    assert_count_bound(len(fill(two, dx)), dx, 2, 2 * math.pi * (0.5 - w) ** 2,
                       2 * math.pi * (0.5 + w) ** 2)


def test_fill_counts_3d():
    dx = 0.04
    w = half_diag(dx, 3)
    R = 1.0
    assert_count_bound(len(fill(Sphere([0, 0, 0], R), dx)), dx, 3,
                       4 / 3 * math.pi * (R - w) ** 3, 4 / 3 * math.pi * (R + w) ** 3)
    R, L = 0.5, 2.0
    cyl = Cylinder([0, 0, 0], [0, 1.2, 1.6], R)
    assert_count_bound(len(fill(cyl, dx)), dx, 3, math.pi * (R - w) ** 2 * (L - 2 * w),
                       math.pi * (R + w) ** 2 * (L + 2 * w))
    ext = ExtrudedPolygon(L_SHAPE, 0, 0.5)
    assert_count_bound(len(fill(ext, dx)), dx, 3, *polygon_bounds(ext.polygon, w, 0.5))


def test_solid_layers_of_a_disc_obstacle():
    dxw, r, h = 0.01, 0.4, 0.02
    T = layers_thickness(2 * h, dxw)
    assert T == layers_for(2 * h, dxw) * dxw
    x, n, depth = solid_particles(Circle([0, 0], r), dxw, thickness=T)
    rho = np.hypot(x[:, 0], x[:, 1])
    assert np.all((depth > 0) & (depth <= T))
    np.testing.assert_allclose(depth, r - rho, rtol=0, atol=1e-15)
    np.testing.assert_allclose(n, x / rho[:, None], rtol=0, atol=1e-15)
    w = half_diag(dxw, 2)
    assert_count_bound(len(x), dxw, 2, math.pi * ((r - w) ** 2 - (r - T + w) ** 2),
                       math.pi * ((r + w) ** 2 - (r - T - w) ** 2))


@pytest.mark.parametrize("dim", [2, 3])
def test_box_tank_equals_box_walls(dim):
    lo, hi = np.array([0.0, 0.0, 0.1][:dim]), np.array([1.0, 0.6, 0.5][:dim])
    dxw = 0.05 if dim == 3 else 0.02
    layers = layers_for(3 * dxw, dxw)
    T = layers * dxw
    inner = Box(lo, hi)
    x, n, depth = solid_particles(inner.grow(T) - inner, dxw, thickness=T, fluid=inner)
    walls = box_walls(lo, hi, dxw, layers, sides=[(True, True)] * dim, rho0=1.0)
    assert len(x) == walls.n
    key = lambda a: {tuple(p) for p in np.round((a - lo) / dxw * 2).astype(int)}  # noqa: E731
    assert key(x) == key(walls.x) and len(key(x)) == len(x)
    order = np.lexsort(x.T[::-1])
    np.testing.assert_allclose(x[order], walls.x[np.lexsort(walls.x.T[::-1])], rtol=0,
                               atol=1e-14)
    n_ref, d_ref = box_wall_geometry(x, np.full(len(x), Kind.WALL), lo, hi)
    np.testing.assert_allclose(n, n_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(depth, d_ref, rtol=0, atol=1e-14)
    fluid = fill(inner, 2 * dxw)                                # the fluid's own lattice
    np.testing.assert_array_equal(fluid, lattice(lo, hi, 2 * dxw))


def _brute_force(shape, dx, floor=-np.inf):
    lo, hi = shape.bounds()
    axes = [a + (np.arange(math.ceil((b - a) / dx)) + 0.5) * dx for a, b in zip(lo, hi)]
    x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, shape.dim)
    s = shape.sdf(x)
    return x[(s < 0) & (s >= floor)]


@pytest.mark.parametrize("name", ["circle", "polygon", "box-hole", "cylinder", "union",
                                  "intersection", "mesh"])
def test_block_culling_equals_brute_force(name):
    shape = Mesh(*icosphere(1)) if name == "mesh" else SHAPES[name]
    dx = 0.03 if shape.dim == 2 else 0.06
    np.testing.assert_array_equal(fill(shape, dx), _brute_force(shape, dx))
    x, _, _ = solid_particles(shape, dx, thickness=2.5 * dx)
    np.testing.assert_array_equal(x, _brute_force(shape, dx, -2.5 * dx))


def test_open_top_tank_equals_box_walls_below_the_top():
    lo, hi, dxw, layers = np.array([0.0, 0.0]), np.array([1.0, 0.5]), 0.025, 3
    T = layers * dxw
    wet = Box(lo, [hi[0], hi[1] + 3 * T])                         # open at y+: carried up
    tank = Box(lo - T, hi + T) - wet
    x, n, depth = solid_particles(tank, dxw, thickness=T, fluid=wet)
    below = x[:, 1] < hi[1]
    walls = box_walls(lo, hi, dxw, layers, sides=[(True, True), (True, False)], rho0=1.0)
    order = np.lexsort(walls.x.T[::-1])
    np.testing.assert_allclose(x[below], walls.x[order], rtol=0, atol=1e-14)
    n_ref, d_ref = box_wall_geometry(x[below], np.full(below.sum(), Kind.WALL), lo, hi)
    np.testing.assert_allclose(n[below], n_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(depth[below], d_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(n[~below], [[np.sign(0.5 - xx[0]), 0] for xx in x[~below]],
                               atol=0)                              # side walls above: level


def test_periodic_channel_walls_equal_box_walls():
    L, H, dxw = 1.0, 0.4, 0.02
    layers = 4
    T = layers * dxw
    slabs = Box([0, -T], [L, 0]) | Box([0, H], [L, H + T])
    wet = HalfSpace([0, 0], [0, -1]) & HalfSpace([0, H], [0, 1])   # the channel, 0 < y < H
    x, n, depth = solid_particles(slabs, dxw, thickness=T, fluid=wet)
    walls = box_walls([0, 0], [L, H], dxw, layers, sides=["periodic", (True, True)], rho0=1.0)
    order = np.lexsort(walls.x.T[::-1])
    np.testing.assert_allclose(x, walls.x[order], rtol=0, atol=1e-14)
    n_ref, d_ref = box_wall_geometry(x, np.full(len(x), Kind.WALL), [-np.inf, 0], [np.inf, H])
    np.testing.assert_allclose(n, n_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(depth, d_ref, rtol=0, atol=1e-14)


def test_unbounded_fill_is_a_config_error():
    with pytest.raises(ConfigError, match="unbounded"):
        fill(HalfSpace([0, 0], [0, 1]), 0.1)
    x = fill(HalfSpace([0, 0.5], [0, 1]) & Box([0, 0], [1, 1]), 0.1)
    assert len(x) == 50 and np.all(x[:, 1] < 0.5)


# --- meshes and STL ----------------------------------------------------------------------

def test_mesh_sdf_matches_winding_number_reference():
    v, f = icosphere(2)
    m = Mesh(v, f)
    mid = (v[f[:, 0]] + v[f[:, 1]]) / 2                        # edge midpoints
    x = np.concatenate([RNG.uniform(-1.3, 1.3, (40, 3)), v[:10] * 1.001, v[10:20] * 0.999,
                        mid[:10] * 1.001, mid[10:20] * 0.999])
    s, q = m.sdf_closest(x)
    s_ref, q_ref = mesh_query_numpy(x, m.triangles)            # sign: winding number
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-14)
    r_in = -float(m.sdf(np.zeros((1, 3)))[0])                  # nearest face from the centre
    r = np.linalg.norm(x, axis=1)
    far = (r < r_in) | (r > 1)                                 # off the gap between spheres
    assert np.array_equal((s < 0)[far], (r < 1)[far])


def test_mesh_cube_fill_equals_box_fill():
    lo, hi = [0.0, 0.0, 0.0], [1.0, 0.5, 0.75]
    m = Mesh(*cube_mesh(lo, hi))
    np.testing.assert_array_equal(fill(m, 0.05), fill(Box(lo, hi), 0.05))


@pytest.mark.parametrize("binary", [True, False])
def test_stl_sphere(tmp_path, binary):
    pytest.importorskip("stl")
    v, f = icosphere(2)
    path = tmp_path / "sphere.stl"
    write_stl(path, v, f, binary=binary)
    m = Mesh.from_stl(path)
    ref = Mesh(v, f)
    assert m.faces.shape == ref.faces.shape
    # STL holds single-precision coordinates: volumes agree to float32 round-off
    assert m.measure() == pytest.approx(ref.measure(), rel=1e-6)
    dx = 0.05
    w = half_diag(dx, 3)
    r_in = float(np.min(np.abs(ref.sdf(np.zeros((1, 3))))))     # the nearest face
    assert_count_bound(len(fill(m, dx)), dx, 3, 4 / 3 * math.pi * (r_in - w) ** 3,
                       4 / 3 * math.pi * (1 + w) ** 3)
    cube = tmp_path / "cube.stl"
    write_stl(cube, *cube_mesh([0, 0, 0], [1, 2, 3]), binary=binary)
    assert Mesh.from_stl(cube).measure() == 6.0                 # integers: float32 exact


def _one_line_config_error(fn, match):
    with pytest.raises(ConfigError, match=match) as e:
        fn()
    assert "\n" not in str(e.value)


def test_stl_errors(tmp_path, monkeypatch):
    pytest.importorskip("stl")
    v, f = cube_mesh([0, 0, 0], [1, 1, 1])
    open_path = tmp_path / "open.stl"
    write_stl(open_path, v, f[:-1], binary=True)
    _one_line_config_error(lambda: Mesh.from_stl(open_path), "not a closed")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"this is not\nan STL file\x00\x01")
    _one_line_config_error(lambda: Mesh.from_stl(garbage), "cannot read STL")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    _one_line_config_error(lambda: Mesh.from_stl(empty), "cannot read STL")
    _one_line_config_error(lambda: Mesh.from_stl(tmp_path / "missing.stl"), "cannot read STL")
    monkeypatch.setitem(sys.modules, "stl", None)                 # the extra not installed
    _one_line_config_error(lambda: Mesh.from_stl(open_path), r"sphsim\[mesh\]")
