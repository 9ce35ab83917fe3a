"""§2 Solid walls: wall-particle geometry and the wall models.

Geometry. :func:`box_walls` lays wall particles on a lattice of spacing ``dxw`` outside a
rectangular fluid box, ``layers`` deep (enough that a fluid particle at the wall sees a full
kernel support: layers = ceil(support·h / dxw), :func:`layers_for`). The seed's walls have
twice the fluid's linear density, dxw = dx/2 (§2). Each wall particle has mass
ρ0 dxw^d, so that its volume tiles the wall region just as fluid volumes tile the fluid.

Wall models (registry :data:`MODELS`, chosen by name; each documents what density and
pressure wall particles carry and why):

``lj`` — the seed's model (§2). Wall particles keep ρ = ρ0 and p = p(ρ0): they
    take part in the density rate (carrying the wall's velocity, so the continuity equation
    sees a solid, moving or not) and in the dissipative force (carrying the wall's velocity:
    that is what imposes no-slip and lets a lid drive the flow), but not in the pressure
    force; the Lennard-Jones repulsion (n1 = 12, n2 = 4, D, r0) alone keeps fluid out.
    Cheap; the truncated pressure sum near the wall is left uncorrected.
``adami`` — Adami, Hu & Adams (2012), *J. Comput. Phys.* 231:7057. Before each force
    evaluation the wall particles' pressure is extrapolated from the fluid, including the
    hydrostatic part of the body force, p_w = Σ_f (p_f + ρ_f g·x_wf) w_wf / Σ_f w_wf, their
    density follows from the inverse Tait law, and their viscous velocity is the ghost
    velocity 2 u_wall − ũ_f (ũ_f the Shepard average of the fluid velocity). Walls then enter
    the pressure force too (with that p_w and ρ_w), which restores a full kernel support for
    the pressure gradient at the wall and imposes no-penetration without a repulsive force;
    the ghost velocity makes the no-slip condition second-order accurate. One extra gather
    over wall particles per force evaluation. The Lennard-Jones force is off unless D is set.
``adami_mirror`` — Adami et al.'s wall pressure and density, as ``adami``, with the no-slip
    mirror velocity of Morris, Fox & Zhu (1997) in the dissipative force instead of Adami's
    ghost velocity: for fluid particle a at distance d_a from the wall surface, wall particle
    b at depth d_b carries u_b = u_w − (d_b/d_a)(u_a − u_w)
    (:func:`~sphsim.forces.mirror_factor`), which continues a linear velocity profile
    through every wall layer. Adami's 2u_w − ũ_b, with ũ_b the fluid's Shepard average
    around b, continues it through the first layer only roughly and through the deeper ones
    hardly at all (their support reaches only the first fluid rows), which makes the wall
    slip by a fraction of a particle spacing: in the lid-driven cavity the flow under the
    lid is about 0.01 U (nx = 50) too slow, an error that halves with dx. Needs each wall
    particle's unit normal and depth (``state.extra['wall_normal']``, ``['wall_depth']``,
    :func:`box_wall_geometry`). Same cost as ``adami``.
"""
from __future__ import annotations

import math

import numpy as np

from .forces import wall_state_sweep
from .state import Kind, ParticleState

__all__ = ["box_walls", "box_wall_geometry", "layers_for", "WallModel", "LJWalls",
           "AdamiWalls", "AdamiMirrorWalls", "MODELS", "get_model"]


def layers_for(support_radius: float, dxw: float) -> int:
    """Number of wall layers for a full kernel support: ceil(radius / dxw)."""
    return max(1, int(math.ceil(support_radius / dxw - 1e-9)))


def box_walls(lo, hi, dxw: float, layers: int, *, sides, rho0: float) -> ParticleState:
    """Wall particles outside the box [lo, hi] (d,), on a lattice of spacing dxw.

    sides: for each axis, a pair (low, high) of booleans saying where there is a wall, or
    the string "periodic" (no wall; the lattice then spans [lo, hi) exactly, so dxw must
    divide the length). Lattice points sit at dxw/2, 3dxw/2, ... from the faces, corners
    included. Returns a ParticleState of kind WALL with ρ = ρ0, m = ρ0 dxw^d, u = 0.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    d = lo.size
    T = layers * dxw
    axes = []
    for k in range(d):
        s = sides[k]
        if isinstance(s, str):
            if s != "periodic":
                raise ValueError(f"unknown side spec {s!r}")
            n = int(round((hi[k] - lo[k]) / dxw))
            if not math.isclose(n * dxw, hi[k] - lo[k], rel_tol=1e-9):
                raise ValueError("wall spacing must divide a periodic length")
            axes.append(lo[k] + (np.arange(n) + 0.5) * dxw)
        else:
            a = lo[k] - (T if s[0] else 0.0)
            b = hi[k] + (T if s[1] else 0.0)
            n = int(round((b - a) / dxw))
            axes.append(a + (np.arange(n) + 0.5) * dxw)
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d)
    outside = np.zeros(X.shape[0], dtype=bool)
    for k in range(d):
        outside |= (X[:, k] < lo[k]) | (X[:, k] > hi[k])
    X = X[outside]
    return ParticleState.block(X, m=rho0 * dxw ** d, rho=rho0, kind=Kind.WALL)


def box_wall_geometry(x, kind, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (into the fluid) and depths of wall particles outside the box [lo, hi]:
    for each wall particle, the nearest point of the box (a face, or an edge / corner for
    particles beyond one) — the wall surface it mirrors across. ``lo``, ``hi`` (d,): use
    ∓inf on periodic axes. Returns (normal (N, d), depth (N,)), zero on fluid rows."""
    x = np.asarray(x, dtype=float)
    n = np.zeros_like(x)
    depth = np.zeros(x.shape[0])
    w = np.asarray(kind) != Kind.FLUID
    v = np.clip(x[w], np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)) - x[w]
    dist = np.linalg.norm(v, axis=1)
    if np.any(dist <= 0):
        raise ValueError("a wall particle lies inside the fluid box")
    n[w] = v / dist[:, None]
    depth[w] = dist
    return n, depth


class WallModel:
    """Interface of a wall model: what walls carry into the sums, refreshed before forces.

    ``walls_in_pressure``: whether wall particles enter the pressure force;
    ``uses_lj``: whether the Lennard-Jones repulsion is on by default;
    ``update(model, state, u_visc)``: set wall ρ, p and the viscous velocity u_visc (N, d);
    ``mirror``: whether walls enter the dissipative force with the mirror velocity
    (needs ``state.extra['wall_normal']`` and ``['wall_depth']``).
    """

    name = "base"
    walls_in_pressure = False
    uses_lj = True
    wall_spacing = 0.5  # default dxw / dx
    mirror = False

    def update(self, model, state: ParticleState, u_visc: np.ndarray) -> None:
        u_visc[state.n_fluid:] = state.u[state.n_fluid:]


class LJWalls(WallModel):
    """The seed's wall model (see the module docstring): ρ0, p(ρ0), wall velocity, LJ."""

    name = "lj"
    walls_in_pressure = False
    uses_lj = True
    wall_spacing = 0.5


class AdamiWalls(WallModel):
    """Adami, Hu & Adams (2012) walls (see the module docstring)."""

    name = "adami"
    walls_in_pressure = True
    uses_lj = False
    wall_spacing = 1.0

    def update(self, model, state: ParticleState, u_visc: np.ndarray) -> None:
        nl = model.neighbors
        e = model.eos
        wall_state_sweep(state.x, state.u, state.rho, state.p, state.n_fluid, nl.offsets,
                         nl.indices, model.box, model.kernel.breaks, model.kernel.coefs,
                         model.h, model.body_acceleration, e.rho0, e.c0, e.xi, e.C, u_visc,
                         state.p, state.rho)


class AdamiMirrorWalls(AdamiWalls):
    """Adami et al. (2012) wall pressure with the Morris et al. (1997) no-slip mirror
    velocity (see the module docstring)."""

    name = "adami_mirror"
    mirror = True


MODELS = {m.name: m for m in (LJWalls, AdamiWalls, AdamiMirrorWalls)}


def get_model(name: str) -> WallModel:
    """A wall model by name: one of :data:`MODELS`."""
    try:
        return MODELS[name]()
    except KeyError:
        raise ValueError(f"unknown wall model {name!r}; known: {', '.join(MODELS)}") from None
