"""A closed triangulated surface (3D), from arrays or an STL file.

:class:`Mesh` holds vertices (V, 3) and triangles (T, 3) of vertex indices. It must be
closed and consistently oriented: every directed edge once, its reverse once (ConfigError
otherwise); an inward-facing mesh (negative enclosed volume) is turned outward.

sdf: the magnitude is the distance to the nearest triangle (closest point on a triangle,
Ericson, *Real-Time Collision Detection*, 2005, §5.1.5); the sign is that of (x − q)·n, q
the nearest surface point and n the angle-weighted pseudo-normal of the vertex, edge or face
q lies on (Bærentzen & Aanæs, *IEEE TVCG* 11, 2005), which is exact for a closed,
consistently oriented surface and needs only the nearest triangle. The generalized winding
number w(x) = Σ Ω_t(x) / 4π (Jacobson et al., *ACM TOG* 32, 2013; solid angles by Van
Oosterom & Strackee, *IEEE TBME* 30, 1983), 1 inside and 0 outside, gives the same sign
from every triangle: the slow reference :func:`mesh_query_numpy` uses it, for tests. The
normal is the unit vector from the nearest surface point. Cost: points × triangles, in one
Numba loop over points (each computed alone: the same bits on any thread count), with a
bounding-sphere test that skips the closest-point computation of far triangles.

Reading STL (ASCII or binary) needs numpy-stl, the optional ``mesh`` extra
(``pip install 'sphsim[mesh]'``). Coincident vertices (equal coordinates) are merged.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..config import ConfigError
from .shapes import Shape, as_points

__all__ = ["Mesh"]


@njit(cache=True)
def _closest_on_triangle(px, py, pz, t):
    """The point of triangle t = (ax, ay, az, bx, …, cz) nearest to p (Ericson §5.1.5)
    and the feature it lies on: 0, 1, 2 the vertex a, b, c; 3, 4, 5 the edge ab, bc, ca;
    6 the face. Scalars throughout: this is the inner loop of every mesh query."""
    ax, ay, az, bx, by, bz, cx, cy, cz = t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 0
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 1
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)
        return ax + s * abx, ay + s * aby, az + s * abz, 3
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 2
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        s = d2 / (d2 - d6)
        return ax + s * acx, ay + s * acy, az + s * acz, 5
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + s * (cx - bx), by + s * (cy - by), bz + s * (cz - bz), 4
    den = 1.0 / (va + vb + vc)
    v, w = vb * den, vc * den
    return ax + v * abx + w * acx, ay + v * aby + w * acy, az + v * abz + w * acz, 6


@njit(cache=True)
def _solid_angle(px, py, pz, t):
    """The signed solid angle of triangle t seen from p (Van Oosterom & Strackee)."""
    ux, uy, uz = t[0] - px, t[1] - py, t[2] - pz
    vx, vy, vz = t[3] - px, t[4] - py, t[5] - pz
    wx, wy, wz = t[6] - px, t[7] - py, t[8] - pz
    lu = math.sqrt(ux * ux + uy * uy + uz * uz)
    lv = math.sqrt(vx * vx + vy * vy + vz * vz)
    lw = math.sqrt(wx * wx + wy * wy + wz * wz)
    det = ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx)
    den = (lu * lv * lw + (ux * vx + uy * vy + uz * vz) * lw
           + (vx * wx + vy * wy + vz * wz) * lu + (wx * ux + wy * uy + wz * uz) * lv)
    return 2.0 * math.atan2(det, den)


@njit(cache=True, parallel=True)
def _mesh_query(x, tri, feature_normal, centroid, radius, sdf, closest):
    """For each point x[i]: the nearest surface point closest[i] and the signed distance
    sdf[i], negative where (x − closest) points against the angle-weighted pseudo-normal
    of the feature (vertex, edge or face) the nearest point lies on, ``feature_normal``
    (T, 7, 3) in the order of :func:`_closest_on_triangle`'s feature codes. ``tri`` (T, 9)
    holds each triangle's vertices; a triangle whose bounding sphere (``centroid``,
    ``radius``) lies farther than the best distance so far is skipped."""
    for i in prange(x.shape[0]):
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        best = np.inf
        qx, qy, qz = px, py, pz
        bt, bf = 0, 6
        for t in range(tri.shape[0]):
            gx, gy, gz = px - centroid[t, 0], py - centroid[t, 1], pz - centroid[t, 2]
            lb = math.sqrt(gx * gx + gy * gy + gz * gz) - radius[t]
            if lb > 0.0 and lb * lb >= best:
                continue
            cx, cy, cz, f = _closest_on_triangle(px, py, pz, tri[t])
            d2 = (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
            if d2 < best:
                best, qx, qy, qz, bt, bf = d2, cx, cy, cz, t, f
        n = feature_normal[bt, bf]
        side = (px - qx) * n[0] + (py - qy) * n[1] + (pz - qz) * n[2]
        dist = math.sqrt(best)
        sdf[i] = -dist if side < 0.0 else dist
        closest[i, 0], closest[i, 1], closest[i, 2] = qx, qy, qz


def pseudo_normals(v, f) -> np.ndarray:
    """Angle-weighted pseudo-normals (Bærentzen & Aanæs, *IEEE TVCG* 11, 2005) of each
    triangle's features (T, 7, 3): its vertices a, b, c (Σ of incident face normals times
    the face's angle there), its edges ab, bc, ca (Σ of the two faces' normals) and its face.
    For a closed, consistently oriented surface the sign of (x − q)·n, q the nearest point
    and n its feature's pseudo-normal, tells inside from outside."""
    t = v[f]
    nf = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    nf /= np.linalg.norm(nf, axis=1)[:, None]
    vert = np.zeros_like(v)
    for k in range(3):
        e1, e2 = t[:, (k + 1) % 3] - t[:, k], t[:, (k + 2) % 3] - t[:, k]
        cos = np.einsum("ij,ij->i", e1, e2) / (np.linalg.norm(e1, axis=1)
                                               * np.linalg.norm(e2, axis=1))
        np.add.at(vert, f[:, k], np.arccos(np.clip(cos, -1.0, 1.0))[:, None] * nf)
    nv = v.shape[0]
    i, j = f, np.roll(f, -1, axis=1)                  # edges ab, bc, ca of each triangle
    key = np.minimum(i, j) * nv + np.maximum(i, j)
    uniq, inv = np.unique(key.ravel(), return_inverse=True)
    edge = np.zeros((uniq.size, 3))
    np.add.at(edge, inv, np.repeat(nf, 3, axis=0))
    out = np.empty((f.shape[0], 7, 3))
    out[:, :3] = vert[f]
    out[:, 3:6] = edge[inv].reshape(-1, 3, 3)
    out[:, 6] = nf
    return np.ascontiguousarray(out)


def mesh_query_numpy(x, tri):
    """The slow, obvious version of the mesh sdf, for tests: (sdf (N,), closest (N, 3)),
    the sign from the generalized winding number (not the pseudo-normals)."""
    sdf = np.empty(x.shape[0])
    closest = np.empty_like(x)
    for i, p in enumerate(x):
        q = np.array([_closest_on_triangle.py_func(*p, t)[:3] for t in tri.reshape(-1, 9)])
        d2 = np.sum((p - q) ** 2, axis=1)
        j = int(np.argmin(d2))
        w = sum(_solid_angle.py_func(*p, t) for t in tri.reshape(-1, 9)) / (4 * math.pi)
        sdf[i] = -math.sqrt(d2[j]) if w > 0.5 else math.sqrt(d2[j])
        closest[i] = q[j]
    return sdf, closest


class Mesh(Shape):
    """A closed, consistently oriented triangulated surface: ``vertices`` (V, 3) and
    ``faces`` (T, 3) vertex indices (see the module docstring)."""

    def __init__(self, vertices, faces, *, name: str = "mesh"):
        v = np.ascontiguousarray(vertices, dtype=float)
        f = np.asarray(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or f.size == 0:
            raise ConfigError(f"{name}: a mesh needs vertices (V, 3) and triangles (T, 3)")
        if not np.all(np.isfinite(v)) or f.min() < 0 or f.max() >= v.shape[0]:
            raise ConfigError(f"{name}: non-finite vertices or triangle indices out of range")
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
        _check_closed(f, v.shape[0], name)
        tri = v[f]
        vol = float(np.sum(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])))) / 6
        if vol < 0:                                  # inward-facing: turn it outward
            f, vol = f[:, ::-1].copy(), -vol
        if not vol > 0:
            raise ConfigError(f"{name}: the surface encloses no volume")
        self.vertices, self.faces, self.name, self._volume = v, f, name, vol
        self.triangles = np.ascontiguousarray(v[f])
        self._pseudo = pseudo_normals(v, f)
        self._flat = np.ascontiguousarray(self.triangles.reshape(-1, 9))
        self._centroid = np.ascontiguousarray(self.triangles.mean(axis=1))
        self._radius = np.linalg.norm(self.triangles - self._centroid[:, None], axis=2).max(1)
        self.dim = 3

    @classmethod
    def from_stl(cls, path) -> "Mesh":
        """The closed surface in the STL file ``path`` (ASCII or binary); ConfigError if
        numpy-stl is missing, the file is unreadable or the surface is not closed."""
        try:
            from stl import mesh as stl_mesh
        except ImportError:
            raise ConfigError("reading STL files needs numpy-stl: "
                              "pip install 'sphsim[mesh]'") from None
        try:
            tri = np.asarray(stl_mesh.Mesh.from_file(str(path)).vectors, dtype=float)
        except Exception as e:                       # numpy-stl raises several kinds
            msg = " ".join(str(e).split())
            raise ConfigError(f"cannot read STL file '{path}': {msg}") from None
        if tri.shape[0] == 0:
            raise ConfigError(f"cannot read STL file '{path}': no triangles in it")
        v, inv = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
        return cls(v, inv.reshape(-1, 3), name=f"STL file '{path}'")

    def sdf_closest(self, x) -> tuple[np.ndarray, np.ndarray]:
        """The signed distance (N,) and the nearest surface point (N, 3) of each point."""
        x = np.ascontiguousarray(as_points(x, 3))
        sdf = np.empty(x.shape[0])
        closest = np.empty_like(x)
        _mesh_query(x, self._flat, self._pseudo, self._centroid, self._radius, sdf, closest)
        return sdf, closest

    def sdf_normal(self, x):
        x = as_points(x, 3)
        sdf, closest = self.sdf_closest(x)
        n = np.empty_like(x)
        on = sdf != 0
        n[on] = (x[on] - closest[on]) / sdf[on, None]
        if not np.all(on):                           # on the surface: the face normal
            n[~on] = self._face_normal(closest[~on])
        return sdf, n

    def _face_normal(self, q):
        t = self.triangles
        nf = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        nf /= np.linalg.norm(nf, axis=1)[:, None]
        j = np.argmin(np.linalg.norm(q[:, None] - self._centroid[None], axis=2), axis=1)
        return nf[j]

    def bounds(self):
        v = self.triangles.reshape(-1, 3)
        return v.min(axis=0), v.max(axis=0)

    def measure(self):
        return self._volume


def _check_closed(f, nv, name):
    """ConfigError unless every directed edge of ``f`` appears once and its reverse once."""
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    key = i * nv + j
    uniq, count = np.unique(key, return_counts=True)
    reverse = np.isin(j * nv + i, uniq)
    bad = int(np.count_nonzero(count > 1)) + int(np.count_nonzero(~reverse))
    if bad:
        raise ConfigError(f"{name} is not a closed, consistently oriented surface: {bad} "
                          "edges are open, shared by more than two triangles or reversed")
