"""Particles from shapes: fluid lattices that fill a region, wall layers inside a solid.

Both lay points on the cell-centred lattice origin + (i + ½) dx (i an integer vector), the
convention of :func:`sphsim.cases.lattice` and :func:`sphsim.walls.box_walls`; ``origin``
defaults to the low corner of the shape's bounds, so a box [lo, hi] filled at dx gives the
same points, in the same order (the last axis fastest), as ``lattice(lo, hi, dx)``. The
sdf is evaluated point by point only in the blocks of the lattice that the surface crosses
(see :func:`_select`).
"""
from __future__ import annotations

import math

import numpy as np

from ..config import ConfigError
from .shapes import Shape

__all__ = ["fill", "solid_particles", "layers_thickness"]

_BLOCK = 1_000_000  # points per sdf evaluation: bounds the temporary arrays
_B = 8              # lattice points per block edge for the Lipschitz culling in _select
_ROUND_OFF = 1e-12  # relative allowance for round-off in the block bounds: a margin only
                    # sends more blocks to the point-by-point test, never changes a result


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
    return axes


def _block_grid(axes):
    """The lattice cut into blocks of up to _B points per axis: each block's first index
    (B, d), its centre (B, d) and the radius (B,) of the ball about it that holds its points."""
    n = [ax.size for ax in axes]
    nb = [-(-k // _B) for k in n]
    if math.prod(nb) > _max_particles():
        raise ConfigError(f"the lattice over the shape's bounds has {math.prod(n):.3g} "
                          "points, far more than this machine can hold; raise dx")
    first = np.stack(np.meshgrid(*[np.arange(k) * _B for k in nb], indexing="ij"),
                     -1).reshape(-1, len(n))
    last = np.minimum(first + _B, n) - 1
    cmin = np.column_stack([ax[first[:, k]] for k, ax in enumerate(axes)])
    cmax = np.column_stack([ax[last[:, k]] for k, ax in enumerate(axes)])
    return first, 0.5 * (cmin + cmax), 0.5 * np.linalg.norm(cmax - cmin, axis=1)


def _select(shape: Shape, axes, floor: float) -> np.ndarray:
    """The lattice points x with floor ≤ sdf(x) < 0, in lattice order (first axis slowest).

    The sdf is 1-Lipschitz, so in a block of radius R about a centre c every point has
    sdf within sdf(c) ± R: a block is dropped, or taken whole, without evaluating its
    points when that interval lies outside, or inside, [floor, 0); only the blocks the
    surface (or the depth ``floor``) crosses are evaluated point by point."""
    d = len(axes)
    n = np.array([ax.size for ax in axes])
    if np.any(n == 0):
        return np.empty((0, d))
    first, centre, radius = _block_grid(axes)
    sc = np.concatenate([shape.sdf(centre[s:s + _BLOCK]) for s in range(0, len(centre), _BLOCK)])
    r = radius + _ROUND_OFF * np.max(np.abs(centre), axis=1)
    whole = (sc + r < 0) & (sc - r >= floor)
    part = ~whole & (sc - r < 0) & (sc + r >= floor)
    local = np.stack(np.meshgrid(*[np.arange(_B)] * d, indexing="ij"), -1).reshape(-1, d)
    per = max(1, _BLOCK // local.shape[0])
    kept = []
    for blocks, test in ((first[whole], False), (first[part], True)):
        for s in range(0, len(blocks), per):
            idx = (blocks[s:s + per, None, :] + local[None]).reshape(-1, d)
            idx = idx[np.all(idx < n, axis=1)]
            if test:
                x = np.column_stack([ax[idx[:, k]] for k, ax in enumerate(axes)])
                sx = shape.sdf(x)
                idx = idx[(sx < 0) & (sx >= floor)]
            kept.append(np.ravel_multi_index(idx.T, n))
    lin = np.sort(np.concatenate(kept)) if kept else np.empty(0, dtype=np.int64)
    if lin.size > _max_particles():
        raise ConfigError(f"the shape holds {lin.size:.3g} lattice points, more than the "
                          f"{_max_particles():.0e} this machine can hold; raise dx")
    idx = np.unravel_index(lin, n)
    return np.column_stack([ax[i] for ax, i in zip(axes, idx)]).reshape(-1, d)


def _max_particles() -> int:
    from ..cases import MAX_PARTICLES
    return MAX_PARTICLES


def fill(region: Shape, dx: float, *, origin=None) -> np.ndarray:
    """The lattice points origin + (i + ½) dx inside ``region`` (sdf < 0), (M, d).

    The region's surface is where the fluid ends: a free surface or a wall's surface. The
    points keep the lattice order (first axis slowest); ``origin`` (d,) defaults to the low
    corner of ``region.bounds()``, so ``fill(Box(lo, hi), dx)`` equals
    ``sphsim.cases.lattice(lo, hi, dx)``."""
    return _select(region, _axes(region, dx, origin), -np.inf)


def solid_particles(solid: Shape, dx: float, *, thickness: float, origin=None,
                    fluid: Shape | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall particles: the lattice points origin + (i + ½) dx inside ``solid`` within
    ``thickness`` of its surface (sdf < 0 and −sdf ≤ thickness), with unit normals and depths.

    dx is the wall spacing (dx/2 for the seed's double-density walls, §2); ``thickness``
    typically ``layers_thickness(support_radius, dx)``. Returns (positions (M, d), normals
    (M, d), depths (M,)), the positions in lattice order:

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
    x = _select(solid, _axes(solid, dx, origin), -float(thickness))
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
