"""Shapes: signed distance functions in 2D and 3D, and their combinations.

Every shape has ``dim`` (2 or 3) and

``sdf(x) -> (N,)``
    the signed distance of each point of ``x`` (N, dim) to the shape's surface, negative
    inside. The primitives' sdf is exact everywhere; a combination's is exact on the
    surface and on one side of it (see :class:`Union`) and elsewhere a lower bound of the
    distance, with the right sign. Every sdf here is 1-Lipschitz (|sdf(x) − sdf(y)| ≤
    |x − y|), which :func:`~sphsim.geometry.fill` relies on to skip whole blocks of the
    lattice; a new shape's sdf must be too.
``contains(x) -> (N,) bool``
    ``sdf(x) < 0``: a point on the surface belongs to neither side.
``normal(x) -> (N, dim)``
    the unit gradient of the sdf: on and near the surface, the outward unit normal of the
    nearest surface point. Analytic for every primitive; a combination takes its active
    operand's.
``bounds() -> (lo, hi)``
    an axis-aligned box (±inf where unbounded) that holds the shape.
``measure()``
    the exact area (2D) or volume (3D) where it has a closed form, ``inf`` where unbounded,
    ``None`` for combinations (:func:`monte_carlo_measure` estimates those).

Combinations: ``a | b`` (union, sdf min), ``a & b`` (intersection, max), ``a - b``
(difference, max(a, −b)) and ``~a`` (complement, −a).
"""
from __future__ import annotations

import math

import numpy as np

from ..config import ConfigError

__all__ = ["Shape", "Box", "Ball", "Circle", "Sphere", "HalfSpace", "Cylinder", "Union",
           "Intersection", "Difference", "Complement", "monte_carlo_measure"]


def as_points(x, dim: int) -> np.ndarray:
    """``x`` as a float array (N, dim); a single point (dim,) becomes (1, dim)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != dim:
        raise ValueError(f"points must have shape (N, {dim}), got {x.shape}")
    return x


def as_vector(v, name: str, dims=(2, 3)) -> np.ndarray:
    """A finite coordinate vector of one of the lengths ``dims`` (ConfigError otherwise)."""
    v = np.array(v, dtype=float).reshape(-1)
    if v.size not in dims or not np.all(np.isfinite(v)):
        raise ConfigError(f"{name} must be {' or '.join(map(str, dims))} finite numbers, "
                          f"got {v.tolist()}")
    return v


def unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to unit length (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=1)
    out = np.zeros_like(v)
    ok = n > 0
    out[ok] = v[ok] / n[ok, None]
    return out


class Shape:
    """Base of all shapes (see the module docstring for the interface)."""

    dim: int

    def sdf_normal(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The signed distance (N,) and its unit gradient (N, dim) at ``x``."""
        raise NotImplementedError

    def sdf(self, x) -> np.ndarray:
        return self.sdf_normal(as_points(x, self.dim))[0]

    def normal(self, x) -> np.ndarray:
        return self.sdf_normal(as_points(x, self.dim))[1]

    def contains(self, x) -> np.ndarray:
        return self.sdf(x) < 0

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.full(self.dim, -np.inf), np.full(self.dim, np.inf)

    def measure(self):
        return None

    def _combine(self, cls, other):
        if not isinstance(other, Shape):
            return NotImplemented
        if other.dim != self.dim:
            raise ConfigError(f"cannot combine a {self.dim}D shape with a {other.dim}D one")
        return cls(self, other)

    def __or__(self, other):
        return self._combine(Union, other)

    def __and__(self, other):
        return self._combine(Intersection, other)

    def __sub__(self, other):
        return self._combine(Difference, other)

    def __invert__(self):
        return Complement(self)


class Box(Shape):
    """The axis-aligned box [lo, hi] (2D or 3D). Exact sdf: outside, the distance to the
    nearest point of the box (a face, an edge or a corner); inside, to the nearest face."""

    def __init__(self, lo, hi):
        self.lo = as_vector(lo, "box lo")
        self.hi = as_vector(hi, "box hi", (self.lo.size,))
        if not np.all(self.hi > self.lo):
            raise ConfigError(f"box hi {self.hi.tolist()} must exceed lo {self.lo.tolist()} "
                              "on every axis")
        self.dim = self.lo.size

    def grow(self, t: float) -> "Box":
        """The box grown by ``t`` on every side (a tank's outer box: ``inner.grow(T)``)."""
        return Box(self.lo - t, self.hi + t)

    def sdf(self, x):
        x = as_points(x, self.dim)
        out = np.linalg.norm(x - np.clip(x, self.lo, self.hi), axis=1)
        gap = np.minimum(np.min(x - self.lo, axis=1), np.min(self.hi - x, axis=1))
        return np.where(out > 0, out, -gap)

    def sdf_normal(self, x):
        x = as_points(x, self.dim)
        v = x - np.clip(x, self.lo, self.hi)          # to the nearest point of the box
        out = np.linalg.norm(v, axis=1)
        gap = np.concatenate([x - self.lo, self.hi - x], axis=1)   # inside: face distances
        k = np.argmin(gap, axis=1)
        d = np.where(out > 0, out, -gap[np.arange(x.shape[0]), k])
        n = np.zeros_like(x)
        o = out > 0
        n[o] = v[o] / out[o, None]
        i = ~o
        axis = k[i] % self.dim
        n[np.flatnonzero(i), axis] = np.where(k[i] < self.dim, -1.0, 1.0)
        return d, n

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def measure(self):
        return float(np.prod(self.hi - self.lo))


class Ball(Shape):
    """The disc (2D) or ball (3D) |x − centre| < radius; exact sdf |x − c| − r."""

    _dims = (2, 3)

    def __init__(self, centre, radius: float):
        self.centre = as_vector(centre, f"{type(self).__name__.lower()} centre", self._dims)
        if not radius > 0:
            raise ConfigError(f"radius must be positive, got {radius!r}")
        self.radius = float(radius)
        self.dim = self.centre.size

    def sdf(self, x):
        return np.linalg.norm(as_points(x, self.dim) - self.centre, axis=1) - self.radius

    def sdf_normal(self, x):
        x = as_points(x, self.dim)
        v = x - self.centre
        r = np.linalg.norm(v, axis=1)
        n = unit(v)
        n[r == 0, 0] = 1.0                            # the centre: any direction
        return r - self.radius, n

    def bounds(self):
        return self.centre - self.radius, self.centre + self.radius

    def measure(self):
        r = self.radius
        return math.pi * r * r if self.dim == 2 else 4.0 / 3.0 * math.pi * r ** 3


class Circle(Ball):
    """A disc in 2D (see :class:`Ball`)."""

    _dims = (2,)


class Sphere(Ball):
    """A ball in 3D (see :class:`Ball`)."""

    _dims = (3,)


class HalfSpace(Shape):
    """The half-space n·(x − point) < 0, ``normal`` its outward normal (2D or 3D); exact
    sdf n̂·(x − point); measure inf. Bounded on one side where the normal is along an axis."""

    def __init__(self, point, normal):
        self.point = as_vector(point, "half-space point")
        n = as_vector(normal, "half-space normal", (self.point.size,))
        if not np.linalg.norm(n) > 0:
            raise ConfigError("half-space normal must be non-zero")
        self.n = n / np.linalg.norm(n)
        self.dim = self.point.size

    def sdf_normal(self, x):
        x = as_points(x, self.dim)
        return (x - self.point) @ self.n, np.broadcast_to(self.n, x.shape).copy()

    def bounds(self):
        lo, hi = super().bounds()
        k = np.flatnonzero(self.n != 0)
        if k.size == 1:
            (hi if self.n[k[0]] > 0 else lo)[k[0]] = self.point[k[0]]
        return lo, hi

    def measure(self):
        return math.inf


def prism(d2, g2, dz, gz):
    """The exact sdf and unit gradient of a right prism from its cross-section's sdf ``d2``
    (N,) with unit gradient ``g2`` (N, 3) and the axial slab's sdf ``dz`` (N,) with unit
    gradient ``gz`` (N, 3): outside, the length of (max(d2, 0), max(dz, 0)); inside, the
    larger of the two."""
    a, b = np.maximum(d2, 0.0), np.maximum(dz, 0.0)
    out = np.hypot(a, b)
    o = out > 0
    d = np.where(o, out, np.maximum(d2, dz))
    n = np.where((d2 >= dz)[:, None], g2, gz)
    n[o] = (a[o, None] * g2[o] + b[o, None] * gz[o]) / out[o, None]
    return d, n


class Cylinder(Shape):
    """The finite, capped circular cylinder of axis p0 → p1 and ``radius`` (3D); exact sdf."""

    def __init__(self, p0, p1, radius: float):
        self.p0 = as_vector(p0, "cylinder p0", (3,))
        self.p1 = as_vector(p1, "cylinder p1", (3,))
        if not radius > 0:
            raise ConfigError(f"cylinder radius must be positive, got {radius!r}")
        self.length = float(np.linalg.norm(self.p1 - self.p0))
        if not self.length > 0:
            raise ConfigError("cylinder p0 and p1 must differ")
        self.axis = (self.p1 - self.p0) / self.length
        self.radius = float(radius)
        self.dim = 3

    def sdf_normal(self, x):
        x = as_points(x, 3)
        t = (x - self.p0) @ self.axis
        radial = x - self.p0 - t[:, None] * self.axis
        r = np.linalg.norm(radial, axis=1)
        g2 = unit(radial)
        if np.any(r == 0):                            # on the axis: any radial direction
            e = np.eye(3)[np.argmin(np.abs(self.axis))]
            g2[r == 0] = unit(np.cross(self.axis, e)[None])[0]
        half = 0.5 * self.length
        s = t - half
        gz = np.where((s >= 0)[:, None], self.axis, -self.axis)
        return prism(r - self.radius, g2, np.abs(s) - half, gz)

    def bounds(self):
        e = self.radius * np.sqrt(np.clip(1.0 - self.axis ** 2, 0.0, 1.0))
        return np.minimum(self.p0, self.p1) - e, np.maximum(self.p0, self.p1) + e

    def measure(self):
        return math.pi * self.radius ** 2 * self.length


class Union(Shape):
    """a ∪ b: sdf min(a, b), exact outside (if a's and b's are); inside a lower bound of
    the distance to the surface."""

    def __init__(self, a: Shape, b: Shape):
        self.a, self.b, self.dim = a, b, a.dim

    def sdf(self, x):
        return np.minimum(self.a.sdf(x), self.b.sdf(x))

    def sdf_normal(self, x):
        (da, na), (db, nb) = self.a.sdf_normal(x), self.b.sdf_normal(x)
        first = da <= db
        return np.where(first, da, db), np.where(first[:, None], na, nb)

    def bounds(self):
        (la, ha), (lb, hb) = self.a.bounds(), self.b.bounds()
        return np.minimum(la, lb), np.maximum(ha, hb)


class Intersection(Shape):
    """a ∩ b: sdf max(a, b), exact inside (if a's and b's are); outside a lower bound."""

    def __init__(self, a: Shape, b: Shape):
        self.a, self.b, self.dim = a, b, a.dim

    def sdf(self, x):
        return np.maximum(self.a.sdf(x), self.b.sdf(x))

    def sdf_normal(self, x):
        (da, na), (db, nb) = self.a.sdf_normal(x), self.b.sdf_normal(x)
        first = da >= db
        return np.where(first, da, db), np.where(first[:, None], na, nb)

    def bounds(self):
        (la, ha), (lb, hb) = self.a.bounds(), self.b.bounds()
        return np.maximum(la, lb), np.minimum(ha, hb)


class Complement(Shape):
    """Everything outside a: sdf −a, exact where a's is; measure inf."""

    def __init__(self, a: Shape):
        self.a, self.dim = a, a.dim

    def sdf(self, x):
        return -self.a.sdf(x)

    def sdf_normal(self, x):
        d, n = self.a.sdf_normal(x)
        return -d, -n

    def measure(self):
        return math.inf


class Difference(Intersection):
    """a − b = a ∩ (not b): sdf max(a, −b), exact inside; outside a lower bound."""

    def __init__(self, a: Shape, b: Shape):
        super().__init__(a, Complement(b))

    def bounds(self):
        return self.a.bounds()


def monte_carlo_measure(shape: Shape, n: int = 1_000_000, *, seed: int = 0
                        ) -> tuple[float, float]:
    """An estimate of the area / volume of a bounded shape from ``n`` uniform points in its
    bounds, and the estimate's standard error (binomial): (estimate, error)."""
    lo, hi = shape.bounds()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ConfigError("monte_carlo_measure needs a bounded shape")
    rng = np.random.default_rng(seed)
    box = float(np.prod(np.maximum(hi - lo, 0.0)))
    hits = 0
    for start in range(0, n, 200_000):
        m = min(200_000, n - start)
        hits += int(np.count_nonzero(shape.contains(lo + rng.random((m, shape.dim)) * (hi - lo))))
    f = hits / n
    return box * f, box * math.sqrt(f * (1.0 - f) / n)
