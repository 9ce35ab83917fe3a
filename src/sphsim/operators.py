"""§4 The SPH interpolation operators, public and functional.

Every operator takes a particle set — positions ``x`` (N, d), masses ``m`` (N,), densities
``rho`` (N,) — a field ``A`` and a smoothing length ``h``, and returns the field it defines at
every particle, summing over all neighbours b of a (a itself included, walls included if they
are in the set). Volumes are V_b = m_b / ρ_b; w_ab = w_h(r_ab), w'_ab e_ab = ∇_a w_h(r_ab)
(§1). Shapes: a scalar field is (N,), a vector field (N, d).

====================  ===========================================================  ========
function              definition (docs/method.md)                                   section
====================  ===========================================================  ========
``J``                 Σ_b V_b A_b w_ab                                               §4
``G``                 Σ_b V_b A_b w'_ab e_ab                                         §4
``D``                 Σ_b V_b A_b · w'_ab e_ab                                       §4
``G_k``               Σ_b V_b (ρ_b^2k A_a + ρ_a^2k A_b) / (ρ_a ρ_b)^k w'_ab e_ab      §4.1
``G_k_tilde``         −ρ_a^−2k Σ_b V_b (ρ_a ρ_b)^k (A_a − A_b) w'_ab e_ab             §4.1
``D_k``               Σ_b V_b (ρ_b^2k A_a + ρ_a^2k A_b) / (ρ_a ρ_b)^k · w'_ab e_ab    §4.1
``D_k_tilde``         −ρ_a^−2k Σ_b V_b (ρ_a ρ_b)^k (A_a − A_b) · w'_ab e_ab           §4.1
``shepard``           γ_a = J{1}_a                                                   §4.2
``J_gamma``           J{A}_a / γ_a                                                   §4.2
``G_gamma``           (G{A}_a − J^γ{A}_a G{1}_a) / γ_a                               §4.2
``D_gamma``           (D{A}_a − J^γ{A}_a · G{1}_a) / γ_a                             §4.2
====================  ===========================================================  ========

Exact identities (any particle set, round-off): ⟨A, D^k{B}⟩ = −⟨G~^k{A}, B⟩ and
⟨A, D~^k{B}⟩ = −⟨G^k{A}, B⟩ with ⟨X, Y⟩ = Σ_a V_a X_a·Y_a (:func:`inner`); J^γ{1} = 1,
G^γ{c} = D^γ{c} = G~^k{c} = D~^k{c} = 0.

``box``: None (open) or the periodic box lengths (d,), lower corner at the origin (0 or inf
marks an open axis). ``kernel``: a registered name (:mod:`sphsim.kernels`) or a Kernel.
``neighbors``: optionally a :class:`~sphsim.neighbors.NeighborList` of the same particles with
radius ≥ the kernel support, to reuse one search for several operators.

All operators share one Numba gather (``prange`` over particles a, a sum over a's neighbours,
no atomics), of the general form Σ_b V_b (P_a Q_b A_a + R_a S_b A_b) × (w_ab or w'_ab e_ab),
compiled as three sweeps (interpolation, gradient, divergence) of the same structure.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import kernels as _kernels
from .neighbors import find_neighbors, min_image, periodic_lengths, wrap

__all__ = ["J", "G", "D", "G_k", "G_k_tilde", "D_k", "D_k_tilde", "shepard", "J_gamma",
           "G_gamma", "D_gamma", "inner", "interpolate"]

_INTERP, _GRAD, _DIV = 0, 1, 2


@njit(cache=True, inline="always")
def _separation(x, L, a, b, d):
    """Minimum-image r_ab = r_a − r_b as scalars (d ≤ 3; unused components 0) and r_ab²."""
    e0 = min_image(x[a, 0] - x[b, 0], L[0])
    r2 = e0 * e0
    e1 = 0.0
    e2 = 0.0
    if d > 1:
        e1 = min_image(x[a, 1] - x[b, 1], L[1])
        r2 += e1 * e1
    if d > 2:
        e2 = min_image(x[a, 2] - x[b, 2], L[2])
        r2 += e2 * e2
    return e0, e1, e2, r2


# The gather, out_a = Σ_b (P_a VQ_b A_a + R_a VS_b A_b) ⊗ (w_ab | w'_ab e_ab) with VQ = V Q and
# VS = V S, in three sweeps of identical structure — a prange over particles a, a sum over the
# row of a's neighbours — one per kind of factor (a branch on the kind inside the pair loop
# would cost time on every pair). Pairs at r_ab ≥ support·h (a longer neighbour list) are
# skipped. Each gather takes 13 arguments: the particles, the list, the kernel table and
# the four factor arrays, all arrays Numba needs as separate arguments of one kernel.

@njit(cache=True, parallel=True)
def _gather_interp(x, L, offsets, indices, breaks, coefs, h, A, P, VQ, R, VS, out):
    """Interpolation: A (N, c), out (N, c), factor w_ab."""
    n, d = x.shape
    nc = A.shape[1]
    rmax = breaks[breaks.shape[0] - 1] * h
    hinv = 1.0 / h
    wnorm = hinv ** d
    for a in prange(n):
        for c in range(nc):
            out[a, c] = 0.0
        Pa = P[a]
        Ra = R[a]
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            e0, e1, e2, r2 = _separation(x, L, a, b, d)
            r = np.sqrt(r2)
            if r >= rmax:
                continue
            ca = Pa * VQ[b]
            cb = Ra * VS[b]
            wab = _kernels.eval_f(r * hinv, breaks, coefs) * wnorm
            for c in range(nc):
                out[a, c] += (ca * A[a, c] + cb * A[b, c]) * wab


@njit(cache=True, parallel=True)
def _gather_grad(x, L, offsets, indices, breaks, dcoefs, h, A, P, VQ, R, VS, out):
    """Gradient: A (N, 1), out (N, d), factor w'_ab e_ab."""
    n, d = x.shape
    rmax = breaks[breaks.shape[0] - 1] * h
    hinv = 1.0 / h
    dnorm = hinv ** (d + 1)
    for a in prange(n):
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        Pa = P[a]
        Ra = R[a]
        Aa = A[a, 0]
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            e0, e1, e2, r2 = _separation(x, L, a, b, d)
            r = np.sqrt(r2)
            if r >= rmax or r2 == 0.0:
                continue
            fr = _kernels.eval_df(r * hinv, breaks, dcoefs) * dnorm / r  # w'_ab / r_ab
            s = (Pa * VQ[b] * Aa + Ra * VS[b] * A[b, 0]) * fr
            acc0 += s * e0
            acc1 += s * e1
            acc2 += s * e2
        out[a, 0] = acc0
        if d > 1:
            out[a, 1] = acc1
        if d > 2:
            out[a, 2] = acc2


@njit(cache=True, parallel=True)
def _gather_div(x, L, offsets, indices, breaks, dcoefs, h, A, P, VQ, R, VS, out):
    """Divergence: A (N, d), out (N, 1), factor · w'_ab e_ab."""
    n, d = x.shape
    rmax = breaks[breaks.shape[0] - 1] * h
    hinv = 1.0 / h
    dnorm = hinv ** (d + 1)
    for a in prange(n):
        acc = 0.0
        Pa = P[a]
        Ra = R[a]
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            e0, e1, e2, r2 = _separation(x, L, a, b, d)
            r = np.sqrt(r2)
            if r >= rmax or r2 == 0.0:
                continue
            ca = Pa * VQ[b]
            cb = Ra * VS[b]
            s = (ca * A[a, 0] + cb * A[b, 0]) * e0
            if d > 1:
                s += (ca * A[a, 1] + cb * A[b, 1]) * e1
            if d > 2:
                s += (ca * A[a, 2] + cb * A[b, 2]) * e2
            acc += s * (_kernels.eval_df(r * hinv, breaks, dcoefs) * dnorm / r)
        out[a, 0] = acc


def _per_particle(v, n, name):
    v = np.asarray(v, dtype=float)
    if v.ndim > 0 and v.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {v.shape}")
    return np.broadcast_to(v, (n,))


def _prepare(x, m, rho, h, kernel, box, neighbors):
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] not in (1, 2, 3):
        raise ValueError(f"x must have shape (N, d) with d in 1..3, got {x.shape}")
    n, d = x.shape
    m, rho = (_per_particle(v, n, name) for v, name in ((m, "m"), (rho, "rho")))
    if not h > 0:
        raise ValueError(f"h must be positive, got {h!r}")
    if np.any(rho <= 0):
        raise ValueError("densities must be positive")
    kern = _kernels.get(kernel, d)
    L = periodic_lengths(box, d)
    # positions in [0, L) on periodic axes (an open box needs no copy)
    xw = wrap(x, L) if np.any(L > 0) else np.ascontiguousarray(x, dtype=float)
    radius = kern.radius(h)
    if neighbors is None:
        neighbors = find_neighbors(xw, radius, L)
    elif neighbors.radius < radius or neighbors.offsets.shape[0] != n + 1:
        raise ValueError("neighbour list does not cover these particles at this kernel support")
    return xw, L, np.ascontiguousarray(m / rho), np.ascontiguousarray(rho), kern, neighbors


def _trim(table):
    """A kernel table without its all-zero highest-power columns (the derivative table is as
    wide as f's): Horner's rule gives bit-identical values in fewer steps."""
    nz = np.flatnonzero(np.any(table != 0.0, axis=0))
    return np.ascontiguousarray(table[:, : (nz[-1] + 1 if nz.size else 1)])


def _run(ctx, h, A, P, Q, R, S, mode):
    xw, L, V, rho, kern, nl = ctx
    n, d = xw.shape
    ncol = {_INTERP: A.shape[1], _GRAD: d, _DIV: 1}[mode]
    out = np.empty((n, ncol))
    args = (np.ascontiguousarray(A, dtype=float), P, V * Q, R, V * S, out)
    if mode == _INTERP:
        _gather_interp(xw, L, nl.offsets, nl.indices, kern.breaks, _trim(kern.coefs), float(h),
                       *args)
    elif mode == _GRAD:
        _gather_grad(xw, L, nl.offsets, nl.indices, kern.breaks, _trim(kern.dcoefs), float(h),
                     *args)
    else:
        _gather_div(xw, L, nl.offsets, nl.indices, kern.breaks, _trim(kern.dcoefs), float(h),
                    *args)
    return out


def _scalar(A, n):
    A = np.asarray(A, dtype=float)
    A = np.broadcast_to(A, (n,)) if A.ndim == 0 else A
    if A.shape != (n,):
        raise ValueError(f"expected a scalar field of shape ({n},), got {A.shape}")
    return A.reshape(n, 1)


def _vector(A, n, d):
    A = np.asarray(A, dtype=float)
    if A.ndim == 1 and A.shape == (d,):
        A = np.broadcast_to(A, (n, d))
    if A.shape != (n, d):
        raise ValueError(f"expected a vector field of shape ({n}, {d}), got {A.shape}")
    return A


def _weights(rho, k, variant):
    """Per-particle factors (P, Q, R, S) of the general gather for each operator family."""
    one = np.ones_like(rho)
    if variant == "plain":
        return np.zeros_like(rho), one, one, one
    rk = rho ** k
    rmk = 1.0 / rk
    if variant == "k":          # (ρ_b/ρ_a)^k A_a + (ρ_a/ρ_b)^k A_b
        return rmk, rk, rk, rmk
    if variant == "k_tilde":    # −(ρ_b/ρ_a)^k (A_a − A_b)
        return -rmk, rk, rmk, rk
    raise ValueError(variant)


def J(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """Field interpolator J{A}_a = Σ_b V_b A_b w_ab (§4).

    A may be (N,) or (N, c); the result has A's shape.
    """
    ctx = _prepare(x, m, rho, h, kernel, box, neighbors)
    n = ctx[0].shape[0]
    A = np.asarray(A, dtype=float)
    A2 = _scalar(A, n) if A.ndim <= 1 else A
    if A2.shape[0] != n:
        raise ValueError(f"field has {A2.shape[0]} rows, particles {n}")
    out = _run(ctx, h, A2, *_weights(ctx[3], 0.0, "plain"), _INTERP)
    return out[:, 0] if A.ndim <= 1 else out


def _grad(x, m, rho, A, h, kernel, box, neighbors, k, variant):
    ctx = _prepare(x, m, rho, h, kernel, box, neighbors)
    A = _scalar(A, ctx[0].shape[0])
    return _run(ctx, h, A, *_weights(ctx[3], k, variant), _GRAD)


def _div(x, m, rho, A, h, kernel, box, neighbors, k, variant):
    ctx = _prepare(x, m, rho, h, kernel, box, neighbors)
    A = _vector(A, *ctx[0].shape)
    return _run(ctx, h, A, *_weights(ctx[3], k, variant), _DIV)[:, 0]


def G(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """Gradient G{A}_a = Σ_b V_b A_b w'_ab e_ab (§4). A (N,) → (N, d)."""
    return _grad(x, m, rho, A, h, kernel, box, neighbors, 0.0, "plain")


def D(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """Divergence D{A}_a = Σ_b V_b A_b · w'_ab e_ab (§4). A (N, d) → (N,)."""
    return _div(x, m, rho, A, h, kernel, box, neighbors, 0.0, "plain")


def G_k(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, k=1.0, neighbors=None):
    """G^k{A}_a = Σ_b V_b (ρ_b^2k A_a + ρ_a^2k A_b)/(ρ_a ρ_b)^k w'_ab e_ab (§4.1).

    Adjoint of −D~^k. At k = 1: ρ_a Σ_b m_b (A_a/ρ_a² + A_b/ρ_b²) w'_ab e_ab.
    """
    return _grad(x, m, rho, A, h, kernel, box, neighbors, k, "k")


def G_k_tilde(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, k=1.0, neighbors=None):
    """G~^k{A}_a = −ρ_a^−2k Σ_b V_b (ρ_a ρ_b)^k (A_a − A_b) w'_ab e_ab (§4.1).

    Adjoint of −D^k; zero for a constant field.
    """
    return _grad(x, m, rho, A, h, kernel, box, neighbors, k, "k_tilde")


def D_k(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, k=1.0, neighbors=None):
    """D^k{A}_a = Σ_b V_b (ρ_b^2k A_a + ρ_a^2k A_b)/(ρ_a ρ_b)^k · w'_ab e_ab (§4.1)."""
    return _div(x, m, rho, A, h, kernel, box, neighbors, k, "k")


def D_k_tilde(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, k=1.0, neighbors=None):
    """D~^k{A}_a = −ρ_a^−2k Σ_b V_b (ρ_a ρ_b)^k (A_a − A_b) · w'_ab e_ab (§4.1).

    The density rate of §5 is dρ_a/dt = −ρ_a D~^k{u}_a.
    """
    return _div(x, m, rho, A, h, kernel, box, neighbors, k, "k_tilde")


def shepard(x, m, rho, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """γ_a = J{1}_a = Σ_b V_b w_ab, the kernel sum (§4.2)."""
    n = np.asarray(x).shape[0]
    return J(x, m, rho, np.ones(n), h, kernel, box, neighbors=neighbors)


def J_gamma(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """Shepard-renormalised interpolator J^γ{A}_a = J{A}_a / γ_a (§4.2).

    J^γ{1} = 1 exactly. A (N,) or (N, c).
    """
    ctx = _prepare(x, m, rho, h, kernel, box, neighbors)
    nl = ctx[5]
    gamma = shepard(x, m, rho, h, kernel, box, neighbors=nl)
    JA = J(x, m, rho, A, h, kernel, box, neighbors=nl)
    return JA / gamma if JA.ndim == 1 else JA / gamma[:, None]


def G_gamma(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """G^γ{A}_a = (G{A}_a − J^γ{A}_a G{1}_a) / γ_a (§4.2); G^γ{c} = 0 exactly."""
    nl = _prepare(x, m, rho, h, kernel, box, neighbors)[5]
    n = np.asarray(x).shape[0]
    gamma = shepard(x, m, rho, h, kernel, box, neighbors=nl)
    JgA = J(x, m, rho, A, h, kernel, box, neighbors=nl) / gamma
    GA = G(x, m, rho, A, h, kernel, box, neighbors=nl)
    G1 = G(x, m, rho, np.ones(n), h, kernel, box, neighbors=nl)
    return (GA - JgA[:, None] * G1) / gamma[:, None]


def D_gamma(x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None, *, neighbors=None):
    """D^γ{A}_a = (D{A}_a − J^γ{A}_a · G{1}_a) / γ_a (§4.2); D^γ{c} = 0 exactly."""
    nl = _prepare(x, m, rho, h, kernel, box, neighbors)[5]
    n = np.asarray(x).shape[0]
    gamma = shepard(x, m, rho, h, kernel, box, neighbors=nl)
    JgA = J(x, m, rho, A, h, kernel, box, neighbors=nl) / gamma[:, None]
    DA = D(x, m, rho, A, h, kernel, box, neighbors=nl)
    G1 = G(x, m, rho, np.ones(n), h, kernel, box, neighbors=nl)
    return (DA - np.einsum("ij,ij->i", JgA, G1)) / gamma


def inner(m, rho, X, Y):
    """Discrete inner product ⟨X, Y⟩ = Σ_a V_a X_a · Y_a (§4.1)."""
    V = np.asarray(m, dtype=float) / np.asarray(rho, dtype=float)
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    XY = X * Y if X.ndim == 1 else np.einsum("ij,ij->i", X, Y)
    return float(np.sum(V * XY))


def interpolate(points, x, m, rho, A, h, kernel=_kernels.DEFAULT, box=None):
    """J^γ{A} evaluated at arbitrary ``points`` (M, d) (§4.2):

        A(p) ≈ Σ_b V_b A_b w(p − x_b) / Σ_b V_b w(p − x_b)

    The probes join the particle set with zero mass, so they see the particles and
    contribute nothing. A point with no particle within the support gets NaN.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    X = np.concatenate([x, points])
    M = np.concatenate([np.broadcast_to(np.asarray(m, dtype=float), (n,)),
                        np.zeros(len(points))])
    R = np.concatenate([np.broadcast_to(np.asarray(rho, dtype=float), (n,)),
                        np.ones(len(points))])
    A = np.asarray(A, dtype=float)
    pad = np.zeros((len(points),) + A.shape[1:])
    JA = J(X, M, R, np.concatenate([A, pad]), h, kernel, box)[n:]
    g = shepard(X, M, R, h, kernel, box)[n:]
    with np.errstate(invalid="ignore", divide="ignore"):
        return JA / g if JA.ndim == 1 else JA / g[:, None]
