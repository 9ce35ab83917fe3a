"""Particles from shapes: fluid lattices that fill a region, wall layers inside a solid.

Both lay points on the cell-centred lattice origin + (i + ½) dx (i an integer vector), the
convention of :func:`sphsim.cases.lattice` and :func:`sphsim.walls.box_walls`; ``origin``
defaults to the low corner of the shape's bounds, so a box [lo, hi] filled at dx gives the
same points, in the same order (the last axis fastest), as ``lattice(lo, hi, dx)``.
"""
from __future__ import annotations

import math

import numpy as np

from ..config import ConfigError
from .shapes import Shape

__all__ = ["fill", "solid_particles", "layers_thickness"]

_BLOCK = 1_000_000  # lattice points per sdf evaluation: bounds the temporary arrays


def _axes(shape: Shape, dx: float, origin) -> list[np.ndarray]:
    """The lattice coordinates along each axis that cover the shape's bounds."""
    if not dx > 0:
        raise ConfigError(f"particle spacing dx must be positive, got {dx!r}")
    lo, hi = shape.bounds()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ConfigError("the shape is unbounded: intersect it with a Box to lay particles")
    origin = lo if origin is None else np.asarray(origin, dtype=float).reshape(-1)
    if origin.size != shape.dim:
        raise ConfigError(f"origin must have {shape.dim} coordinates, got {origin.size}")
    axes = []
    for a, b, o in zip(lo, hi, origin):
        i0 = math.floor((a - o) / dx)
        i1 = math.ceil((b - o) / dx)
        axes.append(o + (np.arange(i0, max(i0, i1)) + 0.5) * dx)
    from ..cases import MAX_PARTICLES
    total = math.prod(ax.size for ax in axes)
    if total > MAX_PARTICLES:
        raise ConfigError(f"the lattice over the shape's bounds has {total:.3g} points, more "
                          f"than the {MAX_PARTICLES:.0e} this machine can hold; raise dx")
    return axes


def _lattice_blocks(axes):
    """The lattice points (as ``np.meshgrid(..., indexing='ij')``, reshaped) in blocks of
    whole slabs along the first axis, in order."""
    d = len(axes)
    per_slab = max(1, math.prod(ax.size for ax in axes[1:]))
    rows = max(1, _BLOCK // per_slab)
    for s in range(0, axes[0].size, rows):
        sub = [axes[0][s:s + rows]] + list(axes[1:])
        yield np.stack(np.meshgrid(*sub, indexing="ij"), -1).reshape(-1, d)


def fill(region: Shape, dx: float, *, origin=None) -> np.ndarray:
    """The lattice points origin + (i + ½) dx inside ``region`` (sdf < 0), (M, d).

    The region's surface is where the fluid ends: a free surface or a wall's surface. The
    points keep the lattice order (first axis slowest); ``origin`` (d,) defaults to the low
    corner of ``region.bounds()``, so ``fill(Box(lo, hi), dx)`` equals
    ``sphsim.cases.lattice(lo, hi, dx)``."""
    out = [x[region.sdf(x) < 0] for x in _lattice_blocks(_axes(region, dx, origin))]
    return np.concatenate(out) if out else np.empty((0, region.dim))


def solid_particles(solid: Shape, dx: float, *, thickness: float, origin=None,
                    fluid: Shape | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall particles: the lattice points origin + (i + ½) dx inside ``solid`` within
    ``thickness`` of its surface (sdf < 0 and −sdf ≤ thickness), with unit normals and depths.

    dx is the wall spacing (dx/2 for the seed's double-density walls, §2); ``thickness``
    typically ``layers_thickness(support_radius, dx)``. Returns (positions (M, d), normals
    (M, d), depths (M,)):

    * ``fluid=None``: normals point out of the solid (the unit gradient of its sdf) and
      depths are −sdf, in (0, thickness]: right where the whole surface of the solid is wet
      (an obstacle, a half-space wall).
    * ``fluid`` given (the region the fluid may occupy): normals point from each particle to
      the nearest point of ``fluid`` and depths are the distance to it, ``fluid.sdf``. Use
      it where the solid also has a dry surface that must not count, e.g. a tank
      ``inner.grow(T) - inner`` with ``fluid=inner``: the walls then mirror across the
      wetted surface as :func:`sphsim.walls.box_wall_geometry` does (a corner particle's
      depth is its distance to the corner, up to √d · thickness).
    """
    if not thickness > 0:
        raise ConfigError(f"wall thickness must be positive, got {thickness!r}")
    keep = []
    for x in _lattice_blocks(_axes(solid, dx, origin)):
        s = solid.sdf(x)
        keep.append(x[(s < 0) & (-s <= thickness)])
    x = np.concatenate(keep) if keep else np.empty((0, solid.dim))
    if fluid is None:
        s, n = solid.sdf_normal(x)
        return x, n, -s
    if fluid.dim != solid.dim:
        raise ConfigError(f"fluid region is {fluid.dim}D, solid {solid.dim}D")
    s, n = fluid.sdf_normal(x)
    if np.any(s <= 0):
        raise ConfigError(f"{int(np.count_nonzero(s <= 0))} wall particles lie inside the "
                          "fluid region: the solid and the fluid overlap")
    return x, -n, s


def layers_thickness(support_radius: float, dxw: float) -> float:
    """The wall thickness that gives a fluid particle at the wall a full kernel support:
    :func:`sphsim.walls.layers_for` layers of spacing dxw."""
    from ..walls import layers_for
    return layers_for(support_radius, dxw) * dxw
