"""§5: the pair-once sweep — the terms of :func:`sphsim.forces.sweep`, with each fluid–fluid
pair evaluated once and added to both particles, deterministically on any thread count.

Blocks. The fluid rows (in cell order, :meth:`~sphsim.state.ParticleState.reorder_fluid`)
are cut into an even number of blocks of consecutive rows, about :data:`BLOCK` rows each
(per dimension), with about equal fluid–fluid entries of the neighbour list each, so that
two threads share them evenly however the fluid's neighbour counts vary (next to a wall,
at a free surface); block k holds rows bounds[k] … bounds[k+1] − 1. The bounds depend on
the particle order and the list alone, never on the thread count. One thread owns a
block and writes only its rows:

- a pair (a, b) with both particles in the block is evaluated once, from the row of the
  lower index, and added to both;
- a pair whose b lies outside the block (in another block, or a wall particle) is evaluated
  from a's row for a only, as the gather sweep does; b's owner evaluates it again for b (a
  wall particle receives nothing: walls are not accelerated).

Two kernels do it: one over every row's one-sided entries (a ``prange`` over ranges of rows
of about equal one-sided entries, :func:`sphsim.threads.equal_work_ranges`, each row's
partial sums written to its own rows of the outputs), then one over the blocks (a
``prange`` over blocks) for the two-sided pairs, each row finished once its own entries
are in (no later row of its block adds to it). A row's two-sided loop adds to its own sums
only and stages each pair's share for b in its block's scratch row; a second loop over
the same entries adds the shares to the b rows (so that the first loop vectorises). No
two threads write the same memory (no atomics), and each particle's sums are added in an
order fixed by the list: its one-sided entries, then what the rows before it in its block
gave it, in row order, then its own two-sided entries. So results are bit for bit the same on 1, 2 or N threads; they differ
from the gather sweep's at round-off only (the same terms, summed in another order).

:class:`~sphsim.paironce_list.PairOnceList` is the neighbour list in that form, made from
the CSR list of :mod:`sphsim.neighbors` by :func:`~sphsim.paironce_list.pair_once_list` each
time it is rebuilt (:mod:`sphsim.paironce_list`): row a lists first
its one-sided neighbours (outside its block), then its two-sided ones (in its block, b > a),
each in the CSR list's order; b ≤ a inside the block (the self pair, and the pairs a row
before has evaluated) is dropped.

Symmetry of each term (x_ba = −x_ab, w'_ba = w'_ab; the coefficients as :mod:`sphsim.pairs`
defines them):

- pressure, G^k: the bracket p_a/ρ_a^(k+1) ρ_b^(k−1) + p_b/ρ_b^(k+1) ρ_a^(k−1) is symmetric,
  so b's coefficient of x_ba is a's with m_a for m_b: b receives −(m_a/m_b) × a's force;
- central dissipative force: u_ba·x_ba = u_ab·x_ab and ρ_a + ρ_b is symmetric: likewise;
- Morris dissipative force: along u_ba = −u_ab, the same coefficient with m_a: likewise;
- density rate, D~^k: u_ba·x_ba = u_ab·x_ab, so b adds m_a ρ_a^(k−1) (u_ab·x_ab) fr, the
  same function with a's mass and factor (symmetric, not antisymmetric);
- δ-SPH diffusion: V_a [(ρ_b − ρ_a) + g·x_ab] fr for b, the same function with (a, b)
  swapped (antisymmetric in its pair weight V_a V_b (…));
- G{1}: V_a fr x_ba, the same with V_a and −x_ab;
- transport stress: b's u_a-part is transport_stress_pair(m_a, 1/ρ_a, δu_a·x_ba, fr) u_a,
  and b's T_b gains m_a fr x_ba (its u_b-part is added after b's sums, as in the gather);
- Lennard-Jones repulsion, walls in the pressure, mirror velocity: wall pairs only, which
  are one-sided.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .forces import SweepSpec, _image
from .kernels import eval_fr_select
from .pairs import (density_diffusion_gradient, density_diffusion_pair, density_diffusion_term,
                    density_pair, mirror_factor, pressure_pair, transport_stress_pair,
                    viscous_morris_pair, viscous_pair, wall_pair)
from .paironce_list import BLOCK, PairOnceList, block_bounds, pair_once_list

__all__ = ["BLOCK", "STAGED", "PairOnceList", "block_bounds", "pair_once_list", "pair_once_sweep",
           "compiled_pair_once"]

# the terms a two-sided pair stages for b (:func:`_make_two_sided`): density rate, δ-SPH,
# G{1}, Morris force, force, stress sum, stress force
STAGED = 7


# Two kernels a variant, each a closure of flags and the kernel table only (as the gather
# sweep's: Numba's cache keys a closure by its cell contents), with the switches of the
# spec as compile-time constants; fastmath: reassociation only (forces._make_sweep says
# why). First the one-sided entries of every row, a's partial sums written to its rows of
# the outputs (and of T and the δ-SPH sum); then, block by block, the two-sided pairs,
# added to both rows, and each row finished once its own entries are in.
def _make_one_sided(spec: SweepSpec, BREAKS, FRCOEFS):
    f = _flags(spec)
    THREE, P0, P1, P2, WALLS = f["THREE"], f["P0"], f["P1"], f["P2"], f["WALLS"]
    FORCE, DRHO, GRADC, VISC, MORRIS = f["FORCE"], f["DRHO"], f["GRADC"], f["VISC"], f["MORRIS"]
    LJ, WIP, MIRROR, STRESS = f["LJ"], f["WIP"], f["MIRROR"], f["STRESS"]
    KONE, DELTA, UNIFORM, DGRAD = f["KONE"], f["DELTA"], f["UNIFORM"], f["DGRAD"]
    DIM = spec.dim

    # 31 arguments, flat arrays and scalars (the gather variant's, the row ranges, the
    # split, the scratch)
    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def one_sided(x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, n_fluid, tasks,
                  offsets, split, indices, L, h, nu, visc_scale, D, r0, wall_n, wall_d, d_min,
                  delta_g, rho_grad, u_shift, acc, drho, grad_c, tm, dds):
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        M0 = m[0] if UNIFORM else 0.0
        L0, L1, L2 = L[0], L[1], L[2] if THREE else 0.0
        for t in prange(tasks.shape[0] - 1):   # ranges of rows of about equal work
            for a in range(tasks[t], tasks[t + 1]):   # a's one-sided entries
                xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2] if THREE else 0.0
                ua0, ua1, ua2 = u[a, 0], u[a, 1], u[a, 2] if THREE else 0.0
                va0, va1, va2 = u_visc[a, 0], u_visc[a, 1], u_visc[a, 2] if THREE else 0.0
                p_rho_k1_a, rho_km1_a, rho_a = p_rho_k1[a], rho_km1[a], rho[a]
                ga0 = ga1 = ga2 = 0.0
                if DGRAD:
                    ga0, ga1 = rho_grad[a, 0], rho_grad[a, 1]
                    ga2 = rho_grad[a, 2] if THREE else 0.0
                ax0 = ax1 = ax2 = gc0 = gc1 = gc2 = t0 = t1 = t2 = dr = dd = 0.0
                for j in range(offsets[a], split[a]):
                    b = indices[j]
                    d0 = _image(xa0 - x[b, 0], L0, P0)
                    d1 = _image(xa1 - x[b, 1], L1, P1)
                    d2 = _image(xa2 - x[b, 2], L2, P2) if THREE else 0.0
                    r2 = d0 * d0 + d1 * d1
                    if THREE:
                        r2 += d2 * d2
                    r2s = r2 if r2 > 0.0 else 1.0
                    fr = eval_fr_select(np.sqrt(r2) * hinv, BREAKS, FRCOEFS) * frnorm
                    wall = WALLS and b >= n_fluid
                    m_b = M0 if UNIFORM else m[b]
                    if DRHO:
                        udotx = (ua0 - u[b, 0]) * d0 + (ua1 - u[b, 1]) * d1
                        if THREE:
                            udotx += (ua2 - u[b, 2]) * d2
                        dr += density_pair(m_b, 1.0 if KONE else rho_km1[b], udotx, fr)
                        if DELTA:
                            dd += density_diffusion_term(
                                wall, rho_a, rho[b], V[b], fr, d0, d1, d2, delta_g, DGRAD,
                                ga0, ga1, ga2, rho_grad, b, THREE)
                    if GRADC:
                        vf = (M0 * inv_rho[b] if UNIFORM and STRESS else V[b]) * fr
                        gc0 += vf * d0
                        gc1 += vf * d1
                        if THREE:
                            gc2 += vf * d2
                    if FORCE:
                        coef = 0.0
                        if WIP or not wall:
                            coef += pressure_pair(p_rho_k1_a, 1.0 if KONE else rho_km1_a,
                                                  p_rho_k1[b], 1.0 if KONE else rho_km1[b], m_b,
                                                  fr)
                        if VISC:
                            if MIRROR and wall:
                                dn = d0 * wall_n[b, 0] + d1 * wall_n[b, 1]
                                if THREE:
                                    dn += d2 * wall_n[b, 2]
                                beta = mirror_factor(dn - wall_d[b], wall_d[b], d_min)
                                w0, w1 = beta * (va0 - u[b, 0]), beta * (va1 - u[b, 1])
                                w2 = beta * (va2 - u[b, 2]) if THREE else 0.0
                            else:
                                w0, w1 = va0 - u_visc[b, 0], va1 - u_visc[b, 1]
                                w2 = va2 - u_visc[b, 2] if THREE else 0.0
                            if MORRIS:
                                cm = visc_scale * viscous_morris_pair(nu, m_b, rho_a, rho[b], fr)
                                ax0 += cm * w0
                                ax1 += cm * w1
                                if THREE:
                                    ax2 += cm * w2
                            else:
                                uvx = w0 * d0 + w1 * d1
                                if THREE:
                                    uvx += w2 * d2
                                coef += visc_scale * viscous_pair(nu, m_b, rho_a, rho[b], uvx,
                                                                  r2s, fr, DIM)
                        if LJ and wall:
                            coef += wall_pair(r2s, r0, D)
                        ax0 += coef * d0
                        ax1 += coef * d1
                        if THREE:
                            ax2 += coef * d2
                        if STRESS:
                            mf = m_b * fr
                            t0 += mf * d0
                            t1 += mf * d1
                            s_b = u_shift[b, 0] * d0 + u_shift[b, 1] * d1
                            if THREE:
                                t2 += mf * d2
                                s_b += u_shift[b, 2] * d2
                            c_b = transport_stress_pair(m_b, inv_rho[b], s_b, fr)
                            ax0 += c_b * u[b, 0]
                            ax1 += c_b * u[b, 1]
                            if THREE:
                                ax2 += c_b * u[b, 2]
                _store(acc, a, ax0, ax1, ax2, FORCE, THREE)
                _store(grad_c, a, gc0, gc1, gc2, GRADC, THREE)
                _store(tm, a, t0, t1, t2, STRESS, THREE)
                if DRHO:
                    drho[a] = dr
                if DELTA:
                    dds[a] = dd

    return one_sided


@njit(cache=True, inline="always")
def _store(out, a, v0, v1, v2, on, three):
    """out[a] = (v0, v1[, v2]) if ``on`` (a constant of the caller)."""
    if on:
        out[a, 0] = v0
        out[a, 1] = v1
        if three:
            out[a, 2] = v2


@njit(cache=True, inline="always")
def _add3(out, b, v0, v1, v2, three):
    """out[b] += (v0, v1[, v2])."""
    out[b, 0] += v0
    out[b, 1] += v1
    if three:
        out[b, 2] += v2


def _make_two_sided(spec: SweepSpec, BREAKS, FRCOEFS):
    f = _flags(spec)
    THREE, P0, P1, P2 = f["THREE"], f["P0"], f["P1"], f["P2"]
    FORCE, DRHO, GRADC, VISC, MORRIS = f["FORCE"], f["DRHO"], f["GRADC"], f["VISC"], f["MORRIS"]
    STRESS, KONE, DELTA, UNIFORM = f["STRESS"], f["KONE"], f["DELTA"], f["UNIFORM"]
    DGRAD = f["DGRAD"]
    DIM = spec.dim

    # 29 arguments, flat arrays and scalars (as the one-sided kernel's, the blocks and the
    # scratch). A pair's share for b is not added to b's rows in the neighbour loop: it is
    # staged in the block's scratch row (sc[blk, term, j − split[a]], in L1) and added in a
    # second loop over the row's two-sided entries, after it. The first loop then stores
    # only to memory it alone writes, and vectorises (Numba marks the arrays of a prange
    # body noalias); a store to b inside it keeps it scalar, at about twice the time an entry
    # (docs/performance.md). Each b receives its terms in the order the pairs are listed.
    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def two_sided(x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, n_fluid, bounds,
                  offsets, split, indices, L, h, nu, visc_scale, k, delta_dc, delta_g,
                  rho_grad, u_shift, acc, drho, grad_c, tm, dds, sc):
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        M0 = m[0] if UNIFORM else 0.0
        mu = M0 if UNIFORM else 1.0   # the mass in the force coefficients (scaled after)
        L0, L1, L2 = L[0], L[1], L[2] if THREE else 0.0
        for blk in prange(bounds.shape[0] - 1):
            for a in range(bounds[blk], bounds[blk + 1]):
                xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2] if THREE else 0.0
                ua0, ua1, ua2 = u[a, 0], u[a, 1], u[a, 2] if THREE else 0.0
                va0, va1, va2 = u_visc[a, 0], u_visc[a, 1], u_visc[a, 2] if THREE else 0.0
                p_rho_k1_a, rho_km1_a, rho_a = p_rho_k1[a], rho_km1[a], rho[a]
                if DGRAD:
                    ga0, ga1 = rho_grad[a, 0], rho_grad[a, 1]
                    ga2 = rho_grad[a, 2] if THREE else 0.0
                m_a = M0 if UNIFORM else m[a]
                V_a = M0 * inv_rho[a] if UNIFORM and STRESS else V[a]
                sa0 = u_shift[a, 0] if STRESS else 0.0
                sa1 = u_shift[a, 1] if STRESS else 0.0
                sa2 = u_shift[a, 2] if STRESS and THREE else 0.0
                ax0 = ax1 = ax2 = gc0 = gc1 = gc2 = t0 = t1 = t2 = dr = dd = 0.0
                s0, s1 = split[a], offsets[a + 1]
                for j in range(s0, s1):
                    i = j - s0
                    b = indices[j]
                    d0 = _image(xa0 - x[b, 0], L0, P0)
                    d1 = _image(xa1 - x[b, 1], L1, P1)
                    d2 = _image(xa2 - x[b, 2], L2, P2) if THREE else 0.0
                    r2 = d0 * d0 + d1 * d1
                    if THREE:
                        r2 += d2 * d2
                    r2s = r2 if r2 > 0.0 else 1.0
                    fr = eval_fr_select(np.sqrt(r2) * hinv, BREAKS, FRCOEFS) * frnorm
                    m_b = M0 if UNIFORM else m[b]
                    if DRHO:
                        udotx = (ua0 - u[b, 0]) * d0 + (ua1 - u[b, 1]) * d1
                        if THREE:
                            udotx += (ua2 - u[b, 2]) * d2
                        c = density_pair(m_b, 1.0 if KONE else rho_km1[b], udotx, fr)
                        dr += c
                        sc[blk, 0, i] = c if UNIFORM and KONE else density_pair(
                            m_a, 1.0 if KONE else rho_km1_a, udotx, fr)
                        if DELTA:
                            if DGRAD:
                                gx = density_diffusion_gradient(
                                    ga0, ga1, ga2, rho_grad[b, 0], rho_grad[b, 1],
                                    rho_grad[b, 2] if THREE else 0.0, d0, d1, d2, THREE)
                            else:
                                gx = delta_g[0] * d0 + delta_g[1] * d1
                                if THREE:
                                    gx += delta_g[2] * d2
                            dd += density_diffusion_pair(rho_a, rho[b], V[b], gx, fr)
                            sc[blk, 1, i] = density_diffusion_pair(rho[b], rho_a, V_a, -gx, fr)
                    if GRADC:
                        vf = (M0 * inv_rho[b] if UNIFORM and STRESS else V[b]) * fr
                        gc0, gc1, gc2 = gc0 + vf * d0, gc1 + vf * d1, gc2 + vf * d2
                        sc[blk, 2, i] = V_a * fr
                    if FORCE:
                        coef = pressure_pair(p_rho_k1_a, 1.0 if KONE else rho_km1_a,
                                             p_rho_k1[b], 1.0 if KONE else rho_km1[b], mu, fr)
                        if VISC:
                            w0, w1 = va0 - u_visc[b, 0], va1 - u_visc[b, 1]
                            w2 = va2 - u_visc[b, 2] if THREE else 0.0
                            if MORRIS:
                                cm = visc_scale * viscous_morris_pair(nu, mu, rho_a, rho[b], fr)
                                ca, cb = (cm, cm) if UNIFORM else (cm * m_b, cm * m_a)
                                ax0, ax1, ax2 = ax0 + ca * w0, ax1 + ca * w1, ax2 + ca * w2
                                sc[blk, 3, i] = cb
                            else:
                                uvx = w0 * d0 + w1 * d1 + (w2 * d2 if THREE else 0.0)
                                coef += visc_scale * viscous_pair(nu, mu, rho_a, rho[b], uvx,
                                                                  r2s, fr, DIM)
                        ca, cb = (coef, coef) if UNIFORM else (coef * m_b, coef * m_a)
                        ax0, ax1, ax2 = ax0 + ca * d0, ax1 + ca * d1, ax2 + ca * d2
                        sc[blk, 4, i] = cb
                        if STRESS:
                            mf = m_b * fr
                            t0, t1, t2 = t0 + mf * d0, t1 + mf * d1, t2 + mf * d2
                            sc[blk, 5, i] = m_a * fr
                            s_b = u_shift[b, 0] * d0 + u_shift[b, 1] * d1
                            s_a = sa0 * d0 + sa1 * d1
                            if THREE:
                                s_b += u_shift[b, 2] * d2
                                s_a += sa2 * d2
                            c_b = transport_stress_pair(m_b, inv_rho[b], s_b, fr)
                            sc[blk, 6, i] = transport_stress_pair(m_a, inv_rho[a], -s_a, fr)
                            ax0, ax1 = ax0 + c_b * u[b, 0], ax1 + c_b * u[b, 1]
                            ax2 += c_b * u[b, 2] if THREE else 0.0
                for j in range(s0, s1):   # b's shares, as staged (x_ab recomputed)
                    i = j - s0
                    b = indices[j]
                    if DRHO:
                        drho[b] += sc[blk, 0, i]
                        if DELTA:
                            dds[b] += sc[blk, 1, i]
                    if GRADC or FORCE:
                        d0 = _image(xa0 - x[b, 0], L0, P0)
                        d1 = _image(xa1 - x[b, 1], L1, P1)
                        d2 = _image(xa2 - x[b, 2], L2, P2) if THREE else 0.0
                    if GRADC:
                        vf = sc[blk, 2, i]
                        _add3(grad_c, b, -vf * d0, -vf * d1, -vf * d2, THREE)
                    if FORCE:
                        if VISC and MORRIS:
                            cb = sc[blk, 3, i]
                            w0, w1 = va0 - u_visc[b, 0], va1 - u_visc[b, 1]
                            w2 = va2 - u_visc[b, 2] if THREE else 0.0
                            _add3(acc, b, -cb * w0, -cb * w1, -cb * w2, THREE)
                        cb = sc[blk, 4, i]
                        _add3(acc, b, -cb * d0, -cb * d1, -cb * d2, THREE)
                        if STRESS:
                            nf = sc[blk, 5, i]
                            _add3(tm, b, -nf * d0, -nf * d1, -nf * d2, THREE)
                            c_a = sc[blk, 6, i]
                            _add3(acc, b, c_a * ua0, c_a * ua1, c_a * ua2, THREE)
                # row a is complete (no later row adds to it): its sums, finished
                if FORCE:
                    ax0, ax1 = acc[a, 0] + ax0, acc[a, 1] + ax1
                    ax2 = acc[a, 2] + ax2 if THREE else 0.0
                    if STRESS:   # the a-part of the stress: u_a (δu_a·T_a) / ρ_a
                        c_a = sa0 * (tm[a, 0] + t0) + sa1 * (tm[a, 1] + t1)
                        if THREE:
                            c_a += sa2 * (tm[a, 2] + t2)
                        c_a *= inv_rho[a]
                        ax0, ax1, ax2 = ax0 + c_a * ua0, ax1 + c_a * ua1, ax2 + c_a * ua2
                    _store(acc, a, ax0, ax1, ax2, True, THREE)
                if GRADC:
                    _store(grad_c, a, grad_c[a, 0] + gc0, grad_c[a, 1] + gc1,
                           grad_c[a, 2] + gc2 if THREE else 0.0, True, THREE)
                if DRHO:
                    dr = drho[a] + dr
                    dd = dds[a] + dd if DELTA else 0.0
                    drho[a] = (dr if KONE else dr * rho_a ** (1.0 - k)) + delta_dc * dd

    return two_sided


_VARIANTS: dict = {}


def compiled_pair_once(spec: SweepSpec, kernel):
    """The two compiled kernels (one-sided, two-sided) of the pair-once variant for ``spec``
    and ``kernel``, made once per process; Numba's cache keeps them on disk, keyed by their
    constants (the blocks and row ranges are arguments, not among them)."""
    key = (spec, kernel.breaks.tobytes(), kernel.frcoefs.tobytes())
    f = _VARIANTS.get(key)
    if f is None:
        breaks, frcoefs = np.array(kernel.breaks), np.array(kernel.frcoefs)
        f = _VARIANTS[key] = (_make_one_sided(spec, breaks, frcoefs),
                              _make_two_sided(spec, breaks, frcoefs))
    return f


def pair_once_sweep(spec: SweepSpec, kernel, particles, pairs: PairOnceList, params, mirror,
                    u_shift: np.ndarray, rho_grad: np.ndarray, out) -> None:
    """The sweep of :func:`sphsim.forces.sweep` over a :class:`PairOnceList`: the same
    arguments, unpacked there (``mirror``, ``u_shift`` and the outputs ``out`` given, empty
    where absent)."""
    one_sided, two_sided = compiled_pair_once(spec, kernel)
    x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, nf = particles
    acc, drho, grad_c = out
    p = params
    # the stress sum T_a and the δ-SPH sum, apart until a's row is complete
    tm = np.empty((nf if spec.stress and spec.force else 0, spec.dim))
    dds = np.empty(nf if spec.delta and spec.drho else 0)
    # each block's scratch row, one line a staged term (sc[blk, term, i]; _make_two_sided)
    sc = np.empty((pairs.bounds.shape[0] - 1, STAGED, pairs.longest))
    one_sided(x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, nf, pairs.tasks,
              pairs.offsets, pairs.split, pairs.indices, p.L, p.h, p.nu, p.visc_scale, p.D,
              p.r0, mirror.normal, mirror.depth, mirror.d_min, p.delta_g, rho_grad, u_shift,
              acc, drho, grad_c, tm, dds)
    two_sided(x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, nf, pairs.bounds,
              pairs.offsets, pairs.split, pairs.indices, p.L, p.h, p.nu, p.visc_scale, p.k,
              p.delta_dc, p.delta_g, rho_grad, u_shift, acc, drho, grad_c, tm, dds, sc)


def _flags(spec: SweepSpec):
    """The compile-time switches of a variant, as the gather sweep derives them."""
    three = spec.dim == 3
    return dict(
        THREE=three, P0=bool(spec.periodic[0]), P1=bool(spec.periodic[1]),
        P2=bool(spec.periodic[2]) if three else False, WALLS=spec.walls, FORCE=spec.force,
        DRHO=spec.drho, GRADC=spec.grad_c, VISC=spec.viscous and spec.force,
        MORRIS=spec.morris, LJ=spec.lj and spec.walls and spec.force,
        WIP=spec.walls_in_pressure, MIRROR=spec.mirror and spec.walls,
        STRESS=spec.stress and spec.force, KONE=spec.k_one, DELTA=spec.delta and spec.drho,
        UNIFORM=spec.uniform_mass, DGRAD=spec.delta_grad)
