"""The element-wise steps of Störmer–Verlet (§3) and of particle shifting on the device,
each the CPU loop of :mod:`sphsim.integrators` with the loop index become the thread index
(the same operations per element, so the same results but for fused multiply-adds)."""
from __future__ import annotations

import math

from numba import cuda, float64

from .launch import TPB, block_max

__all__ = ["drift", "advance1", "advance2", "add2", "copy1", "copy2", "max_speed2",
           "max_displacement2", "shift_velocity", "set1", "permute1", "permute2"]


@cuda.jit
def drift(x, u, rho, drho, n, half_dt, L, with_density):
    """x += u δt/2, wrapped into [0, L) on periodic axes; ρ += dρ/dt δt/2 if asked."""
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        for c in range(x.shape[1]):
            v = x[a, c] + u[a, c] * half_dt
            Lc = L[c]
            if Lc > 0.0:
                if v >= Lc:
                    v -= Lc
                elif v < 0.0:
                    v += Lc
                if v >= Lc:  # -tiny + L rounds to L
                    v = 0.0
            x[a, c] = v
        if with_density:
            rho[a] += drho[a] * half_dt


@cuda.jit
def advance1(out, y, rate, n, dt):
    """out[:n] = y[:n] + rate[:n] δt (1-D; out may be y)."""
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        out[a] = y[a] + rate[a] * dt


@cuda.jit
def advance2(out, y, rate, n, dt):
    """out[:n] = y[:n] + rate[:n] δt, row by row (2-D; out may be y, of another dtype)."""
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        for c in range(y.shape[1]):
            out[a, c] = y[a, c] + rate[a, c] * dt


@cuda.jit
def add2(out, y, z, n):
    """out[:n] = y[:n] + z[:n] (2-D)."""
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        for c in range(y.shape[1]):
            out[a, c] = y[a, c] + z[a, c]


@cuda.jit
def copy1(dst, src, r0, r1):
    """dst[r0:r1] = src[r0:r1] (converted to dst's dtype)."""
    for a in range(r0 + cuda.grid(1), r1, cuda.gridsize(1)):
        dst[a] = src[a]


@cuda.jit
def copy2(dst, src, r0, r1):
    """dst[r0:r1, :] = src[r0:r1, :] (converted to dst's dtype)."""
    for a in range(r0 + cuda.grid(1), r1, cuda.gridsize(1)):
        for c in range(src.shape[1]):
            dst[a, c] = src[a, c]


@cuda.jit
def fill2(dst, r0, r1, v):
    """dst[r0:r1, :] = v."""
    for a in range(r0 + cuda.grid(1), r1, cuda.gridsize(1)):
        for c in range(dst.shape[1]):
            dst[a, c] = v


@cuda.jit
def set1(dst, i, v):
    if cuda.grid(1) == 0:
        dst[i] = v


@cuda.jit
def max_speed2(u, n, out):
    """out[0] = max(out[0], max_a |u_a|²) over a < n (a grid-stride block reduction; the
    maximum is exact, so the result does not depend on the order)."""
    sh = cuda.shared.array(TPB, float64)
    best = 0.0
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        s = 0.0
        for c in range(u.shape[1]):
            s += u[a, c] * u[a, c]
        best = max(best, s)
    b = block_max(sh, best)
    if cuda.threadIdx.x == 0:
        cuda.atomic.max(out, 0, b)


@cuda.jit
def max_displacement2(x, x0, L, n, out):
    """out[0] = max(out[0], max_a |x_a − x0_a|²) under the minimum image (a < n)."""
    sh = cuda.shared.array(TPB, float64)
    best = 0.0
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        s = 0.0
        for c in range(x.shape[1]):
            dx = x[a, c] - x0[a, c]
            Lc = L[c]
            if Lc > 0.0:
                if dx > 0.5 * Lc:
                    dx -= Lc
                elif dx < -0.5 * Lc:
                    dx += Lc
            s += dx * dx
        best = max(best, s)
    b = block_max(sh, best)
    if cuda.threadIdx.x == 0:
        cuda.atomic.max(out, 0, b)


@cuda.jit
def shift_velocity(grad_c, n, coef, umax2, du):
    """δu = −A h |u|max ∇C (:meth:`sphsim.shifting.Shifting.velocity`), coef = −A h and
    |u|max² from :func:`max_speed2` on the device (no read-back)."""
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        s = coef * math.sqrt(umax2[0])
        for c in range(grad_c.shape[1]):
            du[a, c] = grad_c[a, c] * s


@cuda.jit
def permute1(dst, src, order, nf, n):
    """dst[i] = src[order[i]] for i < nf (the fluid), src[i] beyond (the walls)."""
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        dst[i] = src[order[i]] if i < nf else src[i]


@cuda.jit
def permute2(dst, src, order, nf, n):
    """Rows: dst[i] = src[order[i]] for i < nf, src[i] beyond."""
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        j = order[i] if i < nf else i
        for c in range(src.shape[1]):
            dst[i, c] = src[j, c]
