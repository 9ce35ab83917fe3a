"""The renormalised gradient of a scalar over the fluid (docs/method.md §5, δ-SPH).

    ⟨∇A⟩_a = L_a Σ_b V_b (A_b − A_a) ∇_a w_ab,   L_a = [Σ_b V_b (r_b − r_a) ⊗ ∇_a w_ab]⁻¹,

over a's fluid neighbours b (Randles & Libersky 1996). The matrix L_a makes it exact for
every linear field, on any particle arrangement, the truncated support of a particle at a
free surface or next to a wall included: with A = c·r, the sum is
(Σ_b V_b r_ba ⊗ ∇_a w_ab) c = L_a⁻¹ c. Antuono et al. (2010) use it for ⟨∇ρ⟩ in their
δ-SPH term, which then vanishes on every quadratic density field (the exact elliptical
drop's, the hydrostatic one) and diffuses only what is not
(:func:`~sphsim.pairs.density_diffusion_gradient`).

A particle whose neighbours do not span the space (a lone particle, a line of them) has a
singular moment matrix and no defined gradient: it gets ⟨∇A⟩ = 0, where det L_a⁻¹ is below
10⁻³ of that of the full support's, (tr L_a⁻¹ / d)^d (the full support's is the identity).

One row a thread-range, written once: the result is the same bits on any thread count.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .forces import _image
from .kernels import eval_fr_select
from .pairs import density_diffusion_pair

__all__ = ["fluid_gradient", "renormalised_density_rate"]

_SINGULAR = 1e-3   # det below this fraction of (tr/d)^d: no gradient (module docstring)


@njit(cache=True, inline="always")
def _separation(xa0, xa1, xa2, x, b, L0, L1, L2, P0, P1, P2, three, hinv):
    """x_ab = x_a − x_b (minimum images on the periodic axes P) and q = r_ab / h."""
    e0 = _image(xa0 - x[b, 0], L0, P0)
    e1 = _image(xa1 - x[b, 1], L1, P1)
    e2 = _image(xa2 - x[b, 2], L2, P2) if three else 0.0
    r2 = e0 * e0 + e1 * e1
    if three:
        r2 += e2 * e2
    return e0, e1, e2, np.sqrt(r2) * hinv


@njit(cache=True, inline="always")
def _adjugate(m00, m01, m02, m11, m12, m22, three):
    """The adjugate (c00, c01, c02, c11, c12, c22) of the symmetric moment matrix M, its
    determinant, and whether M is regular (det above _SINGULAR of (tr M / d)^d): then
    M⁻¹ = adjugate / det. In 2D only m00, m01, m11 are read."""
    if not three:
        det = m00 * m11 - m01 * m01
        tr = 0.5 * (m00 + m11)
        return m11, -m01, 0.0, m00, 0.0, 0.0, det, det > _SINGULAR * tr * tr
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    c11 = m00 * m22 - m02 * m02
    c12 = m01 * m02 - m00 * m12
    c22 = m00 * m11 - m01 * m01
    det = m00 * c00 + m01 * c01 + m02 * c02
    tr = (m00 + m11 + m22) / 3.0
    return c00, c01, c02, c11, c12, c22, det, det > _SINGULAR * tr * tr * tr


_VARIANTS: dict = {}


def _compiled(dim: int, periodic: tuple, kernel):
    """The gradient pass for ``dim``, the periodic axes and the kernel's table, compiled
    once per process (Numba's cache keeps it on disk, keyed by these constants)."""
    key = (dim, periodic, kernel.breaks.tobytes(), kernel.frcoefs.tobytes())
    f = _VARIANTS.get(key)
    if f is None:
        f = _VARIANTS[key] = _make(dim, periodic, np.array(kernel.breaks),
                                   np.array(kernel.frcoefs))
    return f


def _make(DIM, PERIODIC, BREAKS, FRCOEFS):
    # as the sweeps (sphsim.forces._make_sweep): flags and the kernel table as compile-time
    # constants of a closure, and fastmath reassociation only, so that the neighbour loop's
    # sums vectorise; a wall neighbour enters with the volume 0 of ``Vf`` (a per-pair
    # select on b < n_fluid instead keeps the loop scalar, 2.3 × slower)
    THREE = DIM == 3
    P0, P1 = bool(PERIODIC[0]), bool(PERIODIC[1])
    P2 = bool(PERIODIC[2]) if THREE else False

    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def gradient(x, A, Vf, offsets, indices, tasks, L, h, out):
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        L0, L1, L2 = L[0], L[1], L[2] if THREE else 0.0
        for t in prange(tasks.shape[0] - 1):
            for a in range(tasks[t], tasks[t + 1]):
                m00 = m01 = m02 = m11 = m12 = m22 = 0.0
                g0 = g1 = g2 = 0.0
                xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2] if THREE else 0.0
                Aa = A[a]
                for j in range(offsets[a], offsets[a + 1]):
                    b = indices[j]
                    e0, e1, e2, q = _separation(xa0, xa1, xa2, x, b, L0, L1, L2, P0, P1, P2,
                                                THREE, hinv)
                    # ∇_a w_ab = fr r_ab, so V_b r_ba ⊗ ∇_a w_ab = −V_b fr r_ab ⊗ r_ab
                    fr = eval_fr_select(q, BREAKS, FRCOEFS) * frnorm
                    vf = Vf[b] * fr
                    s = vf * (A[b] - Aa)
                    m00 -= vf * e0 * e0
                    m01 -= vf * e0 * e1
                    m11 -= vf * e1 * e1
                    g0 += s * e0
                    g1 += s * e1
                    if THREE:
                        m02 -= vf * e0 * e2
                        m12 -= vf * e1 * e2
                        m22 -= vf * e2 * e2
                        g2 += s * e2
                c00, c01, c02, c11, c12, c22, det, ok = _adjugate(m00, m01, m02, m11, m12,
                                                                  m22, THREE)
                if not THREE:
                    out[a, 0] = (c00 * g0 + c01 * g1) / det if ok else 0.0
                    out[a, 1] = (c01 * g0 + c11 * g1) / det if ok else 0.0
                else:
                    out[a, 0] = (c00 * g0 + c01 * g1 + c02 * g2) / det if ok else 0.0
                    out[a, 1] = (c01 * g0 + c11 * g1 + c12 * g2) / det if ok else 0.0
                    out[a, 2] = (c02 * g0 + c12 * g1 + c22 * g2) / det if ok else 0.0

    return gradient


def fluid_gradient(x: np.ndarray, A: np.ndarray, V: np.ndarray, n_fluid: int, offsets,
                   indices, tasks, box: np.ndarray, kernel, h: float,
                   out: np.ndarray | None = None) -> np.ndarray:
    """⟨∇A⟩ (n_fluid, d) of the scalar ``A`` over the fluid neighbours of each fluid
    particle (module docstring): rows a < n_fluid of the CSR list (``offsets``,
    ``indices``), in the row ranges ``tasks``; volumes ``V``; ``A`` finite at every
    particle (a wall's enters with the volume 0); ``box`` the periodic lengths (d,), 0 for
    an open axis; ``kernel`` a :class:`~sphsim.kernels.Kernel`."""
    d = x.shape[1]
    out = np.empty((n_fluid, d)) if out is None else out
    L = np.zeros(3)
    L[:d] = box[:d]
    Vf = V.copy()   # the volumes of the fluid, 0 for the walls: they enter no sum
    Vf[n_fluid:] = 0.0
    f = _compiled(d, tuple(bool(v > 0.0) for v in L[:d]), kernel)
    f(x, A, Vf, offsets, indices, tasks, L, float(h), out)
    return out


# -- the renormalised continuity equation ---------------------------------------------------

_RATE_VARIANTS: dict = {}


def _make_rate(DIM, PERIODIC, BREAKS, FRCOEFS):
    # as the gradient pass: flags and the kernel table as constants, reassociation only
    THREE = DIM == 3
    P0, P1 = bool(PERIODIC[0]), bool(PERIODIC[1])
    P2 = bool(PERIODIC[2]) if THREE else False

    # (13 arguments: the particles, the list and the δ-SPH term's constants, flat)
    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def rate(x, u, rho, V, n_fluid, offsets, indices, tasks, L, h, delta_dc, delta_g, out):
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        L0, L1, L2 = L[0], L[1], L[2] if THREE else 0.0
        for t in prange(tasks.shape[0] - 1):
            for a in range(tasks[t], tasks[t + 1]):
                # one pass: the moment matrix M and T_ij = Σ_b V_b f_r (u_a − u_b)_i x_ab,j,
                # so that Σ_b V_b (u_a − u_b)·L_a ∇w = Σ_ij (L_a)_ij T_ij with L_a known
                # only after the pass (L_a symmetric)
                m00 = m01 = m02 = m11 = m12 = m22 = 0.0
                t00 = t01 = t02 = t10 = t11 = t12 = t20 = t21 = t22 = 0.0
                dd = 0.0
                xa0, xa1, xa2 = x[a, 0], x[a, 1], x[a, 2] if THREE else 0.0
                ua0, ua1, ua2 = u[a, 0], u[a, 1], u[a, 2] if THREE else 0.0
                rho_a = rho[a]
                for j in range(offsets[a], offsets[a + 1]):
                    b = indices[j]
                    e0, e1, e2, q = _separation(xa0, xa1, xa2, x, b, L0, L1, L2, P0, P1, P2,
                                                THREE, hinv)
                    fr = eval_fr_select(q, BREAKS, FRCOEFS) * frnorm
                    vf = V[b] * fr
                    w0, w1 = vf * (ua0 - u[b, 0]), vf * (ua1 - u[b, 1])
                    m00 -= vf * e0 * e0
                    m01 -= vf * e0 * e1
                    m11 -= vf * e1 * e1
                    t00 += w0 * e0
                    t01 += w0 * e1
                    t10 += w1 * e0
                    t11 += w1 * e1
                    gx = delta_g[0] * e0 + delta_g[1] * e1
                    if THREE:
                        w2 = vf * (ua2 - u[b, 2])
                        m02 -= vf * e0 * e2
                        m12 -= vf * e1 * e2
                        m22 -= vf * e2 * e2
                        t02 += w0 * e2
                        t12 += w1 * e2
                        t20 += w2 * e0
                        t21 += w2 * e1
                        t22 += w2 * e2
                        gx += delta_g[2] * e2
                    if b < n_fluid:
                        dd += density_diffusion_pair(rho_a, rho[b], V[b], gx, fr)
                # L_a = M_a⁻¹ by the adjugate; the identity where M_a is singular
                c00, c01, c02, c11, c12, c22, det, ok = _adjugate(m00, m01, m02, m11, m12,
                                                                  m22, THREE)
                dr = c00 * t00 + c01 * (t01 + t10) + c11 * t11
                if THREE:
                    dr += (c02 * (t02 + t20) + c12 * (t12 + t21) + c22 * t22)
                if ok:
                    dr /= det
                else:
                    dr = t00 + t11 + t22
                out[a] = rho_a * dr + delta_dc * dd

    return rate


def renormalised_density_rate(x, u, rho, V, n_fluid: int, offsets, indices, tasks,
                              box: np.ndarray, kernel, h: float, delta_dc: float,
                              delta_g: np.ndarray, out: np.ndarray) -> np.ndarray:
    """dρ_a/dt = −ρ_a ⟨∇·u⟩_a + δ-SPH, the continuity equation with the renormalised
    divergence, for every fluid particle a (rows a < n_fluid of the CSR list, in the row
    ranges ``tasks``):

        dρ_a/dt = ρ_a Σ_b V_b (u_a − u_b)·L_a ∇_a w_ab + delta_dc Σ_f V_f (ρ_a − ρ_f − g·x_af) f_r

    over all neighbours b, L_a = [Σ_b V_b r_ba ⊗ ∇_a w_ab]⁻¹ over the same ones (the
    identity where that matrix is singular, the module docstring's test). Exact for every
    linear velocity field on any arrangement, a free surface's truncated support included,
    where the plain sum Σ_b m_b u_ab·∇_a w_ab of the seed's D~ (§4–5) is not: there it sees
    −ρ tr(∇u M_a) for the moment matrix M_a ≠ I, a density change that a stretching or
    compressing surface does not have (±ρ A/2 at the surface of the elliptical drop's
    strain A). The δ-SPH term, over fluid neighbours f, is that of
    :func:`~sphsim.pairs.density_diffusion_pair` with gx = ``delta_g``·x_af (zero for
    ``molteni``, the hydrostatic one for ``fourtakas``). Not the adjoint of the pressure
    force, so the exact energy balance of the pair D~ / G (§4) does not hold with it."""
    d = x.shape[1]
    L = np.zeros(3)
    L[:d] = box[:d]
    g = np.zeros(3)
    g[:d] = np.asarray(delta_g, dtype=float)[:d]
    periodic = tuple(bool(v > 0.0) for v in L[:d])
    key = (d, periodic, kernel.breaks.tobytes(), kernel.frcoefs.tobytes())
    f = _RATE_VARIANTS.get(key)
    if f is None:
        f = _RATE_VARIANTS[key] = _make_rate(d, periodic, np.array(kernel.breaks),
                                             np.array(kernel.frcoefs))
    f(x, u, rho, V, n_fluid, offsets, indices, tasks, L, float(h), float(delta_dc), g, out)
    return out
