"""Polygons: a simple polygon in 2D and its extrusion along z in 3D; exact sdf.

:class:`Polygon` takes its vertices in either orientation (a closing vertex equal to the
first is dropped) and rejects a polygon whose edges cross. The sdf's magnitude is the
distance to the nearest edge, its sign the even–odd (crossing-number) rule; the normal is
the unit vector from the nearest boundary point, so it is exact at corners too.
"""
from __future__ import annotations

import numpy as np

from ..config import ConfigError
from .shapes import Shape, as_points, prism

__all__ = ["Polygon", "ExtrudedPolygon"]

_CHUNK = 1_000_000  # points × edges per block: bounds the temporary arrays (≈ 50 MB)


def _orient(p, q, r):
    """Twice the signed area of the triangles (p, q, r), broadcast."""
    return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
            - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def _crossing_edges(a, b) -> int:
    """How many pairs of non-adjacent edges (a_i → b_i) meet (touching counts)."""
    e = a.shape[0]
    idx = np.arange(e)
    count = 0
    rows = max(1, _CHUNK // e)
    for s in range(0, e, rows):
        i = idx[s:s + rows, None]
        ai, bi = a[i], b[i]
        o1, o2 = _orient(ai, bi, a[None]), _orient(ai, bi, b[None])
        o3, o4 = _orient(a[None], b[None], ai), _orient(a[None], b[None], bi)
        meet = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        collinear = (o1 == 0) & (o2 == 0)
        lo = np.minimum(ai, bi), np.minimum(a, b)[None]
        hi = np.maximum(ai, bi), np.maximum(a, b)[None]
        overlap = np.all((lo[0] <= hi[1]) & (lo[1] <= hi[0]), axis=-1)
        meet &= ~collinear | overlap
        j = idx[None, :]
        adjacent = (j == i) | (j == (i + 1) % e) | (i == (j + 1) % e)
        count += int(np.count_nonzero(meet & ~adjacent & (j > i)))
    return count


class Polygon(Shape):
    """A simple polygon in 2D from its vertices (M, 2), M ≥ 3, in either orientation."""

    def __init__(self, vertices):
        v = np.array(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
            raise ConfigError(f"polygon vertices must be finite (M, 2) numbers, got shape "
                              f"{v.shape}")
        keep = np.any(v != np.roll(v, -1, axis=0), axis=1)   # drop repeated vertices
        v = v[keep]
        if v.shape[0] < 3:
            raise ConfigError("a polygon needs at least 3 distinct vertices")
        self.vertices = v
        self.a, self.b = v, np.roll(v, -1, axis=0)
        self.signed_area = 0.5 * float(np.sum(_orient(np.zeros(2), self.a, self.b)))
        if _crossing_edges(self.a, self.b):
            raise ConfigError("the polygon's edges cross: it must be simple")
        if self.signed_area == 0:
            raise ConfigError("the polygon has zero area")
        e = self.b - self.a
        # outward edge normals: right of each edge for counter-clockwise vertices
        s = 1.0 if self.signed_area > 0 else -1.0
        self.edge_normal = (s * np.stack([e[:, 1], -e[:, 0]], 1)
                            / np.linalg.norm(e, axis=1)[:, None])
        self.dim = 2

    def sdf_normal(self, x):
        x = as_points(x, 2)
        d = np.empty(x.shape[0])
        n = np.empty_like(x)
        rows = max(1, _CHUNK // self.a.shape[0])
        for s in range(0, x.shape[0], rows):
            d[s:s + rows], n[s:s + rows] = self._block(x[s:s + rows])
        return d, n

    def _block(self, x):
        a, b = self.a[None], self.b[None]
        e = b - a
        ax = x[:, None, :] - a
        t = np.clip(np.sum(ax * e, -1) / np.sum(e * e, -1), 0.0, 1.0)
        r = ax - t[..., None] * e                      # from the nearest edge point to x
        d2 = np.sum(r * r, -1)
        j = np.argmin(d2, axis=1)
        k = np.arange(x.shape[0])
        dist = np.sqrt(d2[k, j])
        ya, yb = a[..., 1], b[..., 1]
        py = x[:, None, 1]
        straddle = (ya > py) != (yb > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xcross = a[..., 0] + (py - ya) * e[..., 0] / e[..., 1]
        inside = np.count_nonzero(straddle & (x[:, None, 0] < xcross), axis=1) % 2 == 1
        sdf = np.where(inside, -dist, dist)
        n = self.edge_normal[j].copy()
        on = dist > 0
        n[on] = r[k[on], j[on]] / sdf[on, None]
        return sdf, n

    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def measure(self):
        return abs(self.signed_area)


class ExtrudedPolygon(Shape):
    """The polygon ``vertices`` (M, 2) in the x–y plane extruded over z0 < z < z1 (3D);
    exact sdf."""

    def __init__(self, vertices, z0: float, z1: float):
        self.polygon = Polygon(vertices)
        if not z1 > z0:
            raise ConfigError(f"extrusion z1 = {z1!r} must exceed z0 = {z0!r}")
        self.z0, self.z1 = float(z0), float(z1)
        self.dim = 3

    def sdf_normal(self, x):
        x = as_points(x, 3)
        d2, n2 = self.polygon.sdf_normal(x[:, :2])
        g2 = np.column_stack([n2, np.zeros(x.shape[0])])
        half = 0.5 * (self.z1 - self.z0)
        s = x[:, 2] - 0.5 * (self.z0 + self.z1)
        gz = np.zeros_like(x)
        gz[:, 2] = np.where(s >= 0, 1.0, -1.0)
        return prism(d2, g2, np.abs(s) - half, gz)

    def bounds(self):
        lo, hi = self.polygon.bounds()
        return np.append(lo, self.z0), np.append(hi, self.z1)

    def measure(self):
        return self.polygon.measure() * (self.z1 - self.z0)
