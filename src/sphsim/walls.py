"""§2 Solid walls: wall-particle geometry and the wall models.

Geometry. :func:`box_walls` lays wall particles on a lattice of spacing ``dxw`` outside a
rectangular fluid box, ``layers`` deep (enough that a fluid particle at the wall sees a full
kernel support: layers = ceil(support·h / dxw), :func:`layers_for`). The seed's walls have
twice the fluid's linear density, dxw = dx/2 (§2). Each wall particle has mass
ρ0 dxw^d, so that its volume tiles the wall region just as fluid volumes tile the fluid.

Wall models (registry :data:`MODELS`, chosen by name; each documents what density and
pressure wall particles carry and why):

``lj`` — the seed's model (§2): walls at twice the fluid's linear density, the
    Lennard-Jones repulsion (n1 = 12, n2 = 4, D, r0), and wall particles that are SPH
    particles in every sum — the density rate (carrying the wall's velocity, so the
    continuity equation sees a solid, moving or not), the pressure force and the
    dissipative force. What the seed leaves open is chosen as follows (:class:`LJWalls`).

    Density: the one the continuity equation (§5, its k = 1 form) gives a wall particle over
    its fluid neighbours, dρ_w/dt = Σ_f m_f u_wf·∇_w w_wf, integrated exactly:
    ρ_w = ρ_w(0) + Σ_f m_f [w_wf(t) − w_wf(0)] for a wall at rest or moving rigidly (pairs
    within a rigid wall do not change and are left out; a surface velocity, as the
    cavity's lid sliding along itself, moves no particle and counts as at rest). The
    offsets Σ_f m_f w_wf(0) − ρ_w(0) are taken at the first evaluation and kept in
    ``state.extra['wall_rho_offset']`` (checkpointed with the state). Pressure: p(ρ_w) by
    the Tait law. A wall the fluid presses on is compressed as fluid would be and pushes
    back with the fluid's own pressure there: the pressure sum at a wall has its full
    support, and the fluid at a wall — at a corner, where two walls' particles share the
    load — is held at the flow's density instead of being squeezed against walls that
    carry no pressure. With the wall particles kept at ρ0 and p(ρ0) and out of the
    pressure force, only the repulsion resists the fluid's pressure at the wall, and the
    fluid piles up in the lid-driven cavity's downstream lid corner beyond the weakly
    compressible limit. ρ_w is bounded below by ρ0: a wall pushes on the fluid and does not
    pull it (without the bound a wall the fluid has left, as above a dam break's falling
    free surface, keeps the low density of the fluid's departure and draws it back).

    Dissipative force: wall particles carry Adami et al.'s ghost velocity 2 u_wall − ũ_w
    (ũ_w the Shepard average of the fluid velocity around w, the refinement §2 names),
    which continues the fluid's velocity through the wall; with the wall's own velocity
    the no-slip condition is first order and the fluid slips along a moving wall.

    Repulsion: the defaults r0 = wall spacing and D = ½ (c0 r0 / h)²
    (:class:`~sphsim.model.WCSPH`) keep it a backstop that acts only within r0 of a wall
    particle; the wall pressure is what holds the fluid at its density. One gather over
    the wall particles per force evaluation, as ``adami``.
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

from numba import njit, prange

from .eos import tait_density, tait_pressure
from .kernels import eval_f_select
from .neighbors import NeighborList, min_image, reuse_indices
from .state import Kind, ParticleState
from .threads import equal_work_ranges

__all__ = ["box_walls", "box_wall_geometry", "layers_for", "WallModel", "LJWalls",
           "AdamiWalls", "AdamiMirrorWalls", "MODELS", "get_model", "wall_fluid_sums",
           "continuity_wall_state", "fluid_rows_of_walls", "wall_fluid_gather",
           "wall_state_sweep"]


# (16 arguments: one wall particle, the arrays it reads, the kernel table and which axes
# are periodic, flat, as the two wall sweeps that call it inside their loops hold them)
@njit(cache=True, inline="always")
def wall_fluid_gather(w, x, u, a, b, g, n_fluid, offsets, indices, L, breaks, coefs, hinv,
                      p0, p1, p2):
    """The sums over the fluid neighbours f of wall particle w that both wall models use:

        (Σ_f w_wf,  Σ_f (a_f + b_f g·x_wf) w_wf,  Σ_f u_f w_wf  as three components)

    with w_wf the kernel's shape f(r/h), not yet scaled by h^−d. Adami et al.'s wall
    pressure takes a = p, b = ρ and g the body acceleration (their eq. 27); the
    continuity walls take a = m and g = 0, for which a + b g·x is a exactly. ``p0``,
    ``p1``, ``p2``: whether each axis is periodic (minimum images there only). The kernel
    is evaluated without a branch (:func:`~sphsim.kernels.eval_f_select`): a pair beyond
    the support adds exact zeros. Inlined, so that a caller's compile-time table and axes
    (:func:`_make_wall_state_sweep`) make it the fast gather."""
    three = x.shape[1] == 3
    g2 = g[2] if three else 0.0
    sw = 0.0
    sa = 0.0
    su0 = 0.0
    su1 = 0.0
    su2 = 0.0
    # components as scalars: a per-particle temporary array would cost a heap allocation
    xw0 = x[w, 0]
    xw1 = x[w, 1]
    xw2 = x[w, 2] if three else 0.0
    for j in range(offsets[w], offsets[w + 1]):
        f = indices[j]
        if f >= n_fluid:
            continue
        d0 = xw0 - x[f, 0]
        d1 = xw1 - x[f, 1]
        d2 = xw2 - x[f, 2] if three else 0.0
        if p0:
            d0 = min_image(d0, L[0])
        if p1:
            d1 = min_image(d1, L[1])
        if p2:
            d2 = min_image(d2, L[2])
        r2 = d0 * d0 + d1 * d1 + d2 * d2
        gx = g[0] * d0 + g[1] * d1 + g2 * d2
        wk = eval_f_select(np.sqrt(r2) * hinv, breaks, coefs)
        sw += wk
        sa += (a[f] + b[f] * gx) * wk
        su0 += u[f, 0] * wk
        su1 += u[f, 1] * wk
        if three:
            su2 += u[f, 2] * wk
    return sw, sa, su0, su1, su2


def wall_state_sweep(x, u, rho, p, n_fluid, offsets, indices, tasks, L, kernel, h, g,
                     rho0, c0, xi, C, u_visc, p_out, rho_out):
    """Adami, Hu & Adams (2012) wall state, for every wall particle w ≥ n_fluid:

        p_w = [Σ_f p_f w_wf + g·Σ_f ρ_f x_wf w_wf] / Σ_f w_wf       (their eq. 27, fixed wall)
        ρ_w = Tait⁻¹(p_w),   ũ_w = Σ_f u_f w_wf / Σ_f w_wf,   u_visc_w = 2 u_w − ũ_w

    over fluid neighbours f (the sums of :func:`wall_fluid_gather`, bit for bit). g is the
    body acceleration (d,). A wall particle with no fluid neighbour keeps p(ρ0), ρ0 and its
    own velocity (it has no effect on the fluid anyway). A prange over the row ranges
    ``tasks`` (bounds covering n_fluid … N − 1; equal in work,
    :func:`sphsim.threads.equal_work_ranges`), compiled per dimension, periodic axes and
    ``kernel`` (its table a constant: :func:`_wall_state_variant`)."""
    periodic = tuple(bool(v > 0.0) for v in L[:x.shape[1]])
    _wall_state_variant(x.shape[1], periodic, kernel)(
        x, u, rho, p, n_fluid, offsets, indices, tasks, L, h, g, rho0, c0, xi, C, u_visc,
        p_out, rho_out)


_WALL_VARIANTS: dict = {}


def _wall_state_variant(dim: int, periodic: tuple, kernel):
    key = (dim, periodic, kernel.breaks.tobytes(), kernel.coefs.tobytes())
    f = _WALL_VARIANTS.get(key)
    if f is None:
        f = _WALL_VARIANTS[key] = _make_wall_state_sweep(
            dim, periodic, np.array(kernel.breaks), np.array(kernel.coefs))
    return f


def _make_wall_state_sweep(dim, periodic, BREAKS, COEFS):
    # The kernel table and the axes are compile-time constants of the inlined
    # wall_fluid_gather, as in the fluid sweeps (sphsim.forces): the piece is selected
    # without a branch, open axes take no minimum image, and the skin pairs (beyond the
    # support) add exact zeros instead of a data-dependent branch; no fastmath, so the
    # state is the same bit for bit as with the table passed as arrays. 3D dam break at
    # nx = 16, one thread: 21.8 → 11.2 ns a wall-row entry (docs/performance.md).
    # (closure cells: flags and arrays only, which Numba's cache keys the variants by)
    THREE = dim == 3
    P0 = bool(periodic[0])
    P1 = bool(periodic[1])
    P2 = bool(periodic[2]) if THREE else False

    # 18 arguments: arrays and scalars only, as AdamiWalls holds them
    @njit(cache=True, parallel=True)
    def sweep(x, u, rho, p, n_fluid, offsets, indices, tasks, L, h, g, rho0, c0, xi, C,
              u_visc, p_out, rho_out):
        hinv = 1.0 / h
        B = rho0 * c0 * c0
        p_rest = tait_pressure(rho0, rho0, B, xi, C)   # (the dry walls', once)
        for t in prange(tasks.shape[0] - 1):
            for w in range(tasks[t], tasks[t + 1]):
                sw, sa, su0, su1, su2 = wall_fluid_gather(w, x, u, p, rho, g, n_fluid, offsets,
                                                          indices, L, BREAKS, COEFS, hinv,
                                                          P0, P1, P2)
                if sw > 0.0:
                    p_out[w] = sa / sw
                    rho_out[w] = tait_density(p_out[w], rho0, B, xi, C)
                    u_visc[w, 0] = 2.0 * u[w, 0] - su0 / sw
                    u_visc[w, 1] = 2.0 * u[w, 1] - su1 / sw
                    if THREE:
                        u_visc[w, 2] = 2.0 * u[w, 2] - su2 / sw
                else:
                    p_out[w] = p_rest
                    rho_out[w] = rho0
                    for c in range(x.shape[1]):
                        u_visc[w, c] = u[w, c]

    return sweep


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


@njit(cache=True, parallel=True)
def _count_fluid(offsets, indices, n_fluid, counts):
    for w in prange(n_fluid, offsets.shape[0] - 1):
        c = 0
        for j in range(offsets[w], offsets[w + 1]):
            if indices[j] < n_fluid:
                c += 1
        counts[w] = c


@njit(cache=True, parallel=True)
def _fill_fluid(offsets, indices, n_fluid, out_offsets, out_indices):
    for w in prange(n_fluid, offsets.shape[0] - 1):
        k = out_offsets[w]
        for j in range(offsets[w], offsets[w + 1]):
            f = indices[j]
            if f < n_fluid:
                out_indices[k] = f
                k += 1


def fluid_rows_of_walls(nl: NeighborList, n_fluid: int,
                        reuse: NeighborList | None = None) -> NeighborList:
    """The wall rows of ``nl`` with their fluid neighbours only, in the list's order; the
    fluid rows empty. The wall state (both models) sums over a wall particle's fluid
    neighbours: in a tank most wall particles see no fluid and most of a full wall row's
    neighbours are walls (the serial solver's search leaves them out already, the
    processes' lists of :mod:`sphsim.parallel` do not). Made once per neighbour search
    (:meth:`sphsim.model.WCSPH.wall_rows`); the sums over it equal those over ``nl`` bit
    for bit (same terms, same order). Its ``tasks`` cut the wall rows into ranges of equal
    work: the walls next to the fluid are few, often all at one end of the wall rows,
    which an even split of the rows would give to one thread. ``reuse``: a list this one
    replaces (its arrays are overwritten where they fit)."""
    n = nl.offsets.shape[0] - 1
    if reuse is not None and reuse.offsets.shape == (n + 1,):
        offsets = reuse.offsets
    else:
        offsets = np.empty(n + 1, dtype=nl.offsets.dtype)
    counts = np.zeros(n + 1, dtype=nl.offsets.dtype)
    _count_fluid(nl.offsets, nl.indices, n_fluid, counts[1:])
    np.cumsum(counts, out=offsets)
    total = int(offsets[-1])
    indices = reuse_indices(None if reuse is None else reuse.indices, total, nl.indices.dtype)
    _fill_fluid(nl.offsets, nl.indices, n_fluid, offsets, indices)
    return NeighborList(offsets=offsets, indices=indices, radius=nl.radius, box=nl.box,
                        tasks=equal_work_ranges(offsets, n_fluid, n))


# 13 arguments, flat: the particles, the list and its row ranges, the kernel table and the
# outputs, as a Numba kernel takes them
@njit(cache=True, parallel=True)
def wall_fluid_sums(x, u, m, n_fluid, offsets, indices, tasks, L, breaks, coefs, h, mass_sum,
                    u_visc):
    """For every wall particle w ≥ n_fluid, over its fluid neighbours f:

        mass_sum[w − n_fluid] = Σ_f m_f w_wf,    u_visc[w] = 2 u_w − Σ_f u_f w_wf / Σ_f w_wf

    (the fluid mass within w's kernel and Adami et al.'s ghost velocity; u_visc[w] = u_w
    for a wall particle with no fluid neighbour, which has no effect on the fluid), a
    prange over the row ranges ``tasks`` (bounds, covering n_fluid … N − 1)."""
    d = x.shape[1]
    three = d == 3
    hinv = 1.0 / h
    norm = hinv ** d
    p0, p1 = L[0] > 0.0, L[1] > 0.0
    p2 = L[2] > 0.0 if x.shape[1] == 3 else False
    g0 = np.zeros(d)   # no body force term: a + b g·x is m exactly
    for t in prange(tasks.shape[0] - 1):
        for w in range(tasks[t], tasks[t + 1]):
            sw, sm, su0, su1, su2 = wall_fluid_gather(w, x, u, m, m, g0, n_fluid, offsets,
                                                      indices, L, breaks, coefs, hinv, p0, p1,
                                                      p2)
            mass_sum[w - n_fluid] = sm * norm
            if sw > 0.0:
                u_visc[w, 0] = 2.0 * u[w, 0] - su0 / sw
                u_visc[w, 1] = 2.0 * u[w, 1] - su1 / sw
                if three:
                    u_visc[w, 2] = 2.0 * u[w, 2] - su2 / sw
            else:
                for c in range(d):
                    u_visc[w, c] = u[w, c]


@njit(cache=True)
def continuity_wall_state(mass_sum, offset, n_fluid, rho0, K, xi, C, rho, p):
    """Wall density and pressure of the ``lj`` model: for every wall particle w ≥ n_fluid,
    ρ_w = max(mass_sum[w − n_fluid] − offset[w], ρ0) and p_w = p(ρ_w) (Tait, K = ρ0 c0²)."""
    for w in range(n_fluid, rho.shape[0]):
        r = max(mass_sum[w - n_fluid] - offset[w], rho0)
        rho[w] = r
        p[w] = tait_pressure(r, rho0, K, xi, C)


class LJWalls(WallModel):
    """The seed's wall model (see the module docstring): walls at twice the fluid's linear
    density in every sum, their density by the continuity equation over the fluid
    (bounded below by ρ0), their pressure by the Tait law, Adami et al.'s ghost velocity in
    the dissipative force, and the Lennard-Jones repulsion."""

    name = "lj"
    walls_in_pressure = True
    uses_lj = True
    wall_spacing = 0.5

    def update(self, model, state: ParticleState, u_visc: np.ndarray) -> None:
        nf = state.n_fluid
        if state.n == nf:
            return
        nl = model.wall_rows(state)
        mass_sum = np.empty(state.n - nf)
        wall_fluid_sums(state.x, state.u, state.m, nf, nl.offsets, nl.indices, nl.tasks,
                        model.box,
                        model.kernel.breaks, model.kernel.coefs, model.h, mass_sum, u_visc)
        off = state.extra.get("wall_rho_offset")
        if off is None or off.shape != (state.n,):
            # the continuity integral's start: ρ_w(0) at the first evaluation (zeros on the
            # fluid rows, so that the fluid's reordering leaves the array as it is)
            off = np.zeros(state.n)
            off[nf:] = mass_sum - state.rho[nf:]
            state.extra["wall_rho_offset"] = off
        e = model.eos
        continuity_wall_state(mass_sum, off, nf, e.rho0, e.rho0 * e.c0 * e.c0, e.xi, e.C,
                              state.rho, state.p)


class AdamiWalls(WallModel):
    """Adami, Hu & Adams (2012) walls (see the module docstring)."""

    name = "adami"
    walls_in_pressure = True
    uses_lj = False
    wall_spacing = 1.0

    def update(self, model, state: ParticleState, u_visc: np.ndarray) -> None:
        nl = model.wall_rows(state)
        e = model.eos
        wall_state_sweep(state.x, state.u, state.rho, state.p, state.n_fluid, nl.offsets,
                         nl.indices, nl.tasks, model.box, model.kernel, model.h,
                         model.body_acceleration, e.rho0, e.c0, e.xi, e.C, u_visc, state.p,
                         state.rho)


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
