"""Corrected pressure force against corrected continuity, for a case without walls: the
study behind the elliptical drop's ``continuity = renormalised`` (docs/free-surface-
validation.md). It replaces, in this process only, the model's acceleration by the
symmetric pressure force with the Randles–Libersky matrix (Bonet & Lok 1999),

    a_a = −Σ_b m_b (p_a/ρ_a² + p_b/ρ_b²) L_a ∇_a w_ab          (KGC=1; KGC=0: L_a = I),

and, with KGC_DRHO=1, the continuity part of the density rate by Σ_b m_b u_ab·L_a ∇_a w_ab
(the δ-SPH term kept); NOWALL=1 keeps L_a = I where a particle has a wall neighbour. Then
it runs the case and prints its validation rows:

    PYTHONPATH=src KGC=1 KGC_DRHO=0 OV='{"continuity": "k_family"}' \
        python tools/continuity_study.py NX OUT

(``CASE`` names another case, default elliptical_drop; ``OV`` its parameters, as JSON;
2D; the replaced acceleration is the pressure force alone, without gravity, viscosity
or wall forces: for the drop, which has none of them. ``DIFF=1`` keeps the model's whole
acceleration and swaps only its pressure force, (KGC) corrected for uncorrected: for a
case with gravity and walls, such as the standing wave.) ``continuity =
k_family`` in ``OV`` keeps the case's own renormalised rate from being applied too.
"""
import importlib
import json
import math
import os
import sys

import numpy as np
from numba import njit, prange

import sphsim.model as M
from sphsim.kernels import eval_fr
from sphsim.runner import run_case


NOWALL = bool(int(os.environ.get("NOWALL", "0")))


@njit(cache=False)
def pair(x, a, b, breaks, frcoefs, hinv, frnorm):
    """x_ab and w'_ab / r_ab of the pair (a, b), 2D, open axes."""
    d0, d1 = x[a, 0] - x[b, 0], x[a, 1] - x[b, 1]
    return d0, d1, eval_fr(math.sqrt(d0 * d0 + d1 * d1) * hinv, breaks, frcoefs) * frnorm


@njit(cache=False)
def correction(x, m, rho, a, offsets, indices, nf, breaks, frcoefs, hinv, frnorm, on):
    """(L00, L01, L11) of the Randles–Libersky matrix of a, the identity where it is
    singular, where ``on`` is false, or (NOWALL) where a has a wall neighbour."""
    m00 = m01 = m11 = 0.0
    wall = False
    for j in range(offsets[a], offsets[a + 1]):
        b = indices[j]
        wall = wall or b >= nf
        d0, d1, fr = pair(x, a, b, breaks, frcoefs, hinv, frnorm)
        v = m[b] / rho[b] * fr
        m00 -= v * d0 * d0
        m01 -= v * d0 * d1
        m11 -= v * d1 * d1
    det = m00 * m11 - m01 * m01
    if not on or det < 1e-3 * (0.5 * (m00 + m11)) ** 2 or (NOWALL and wall):
        return 1.0, 0.0, 1.0
    return m11 / det, -m01 / det, m00 / det


@njit(parallel=True, cache=False)
def kgc_acc(x, m, rho, p, offsets, indices, nf, breaks, frcoefs, h, out, mode):
    hinv = 1.0 / h
    frnorm = hinv ** 4
    for a in prange(nf):
        L00, L01, L11 = correction(x, m, rho, a, offsets, indices, nf, breaks, frcoefs,
                                   hinv, frnorm, mode != 0)
        pa = p[a] / (rho[a] * rho[a])
        ax = ay = 0.0
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            d0, d1, fr = pair(x, a, b, breaks, frcoefs, hinv, frnorm)
            c = -m[b] * (pa + p[b] / (rho[b] * rho[b])) * fr
            ax += c * (L00 * d0 + L01 * d1)
            ay += c * (L01 * d0 + L11 * d1)
        out[a, 0] = ax
        out[a, 1] = ay


@njit(parallel=True, cache=False)
def kgc_drho(x, m, rho, u, offsets, indices, nf, breaks, frcoefs, h, unc, cor):
    hinv = 1.0 / h
    frnorm = hinv ** 4
    for a in prange(nf):
        L00, L01, L11 = correction(x, m, rho, a, offsets, indices, nf, breaks, frcoefs,
                                   hinv, frnorm, True)
        su = sc = 0.0
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            d0, d1, fr = pair(x, a, b, breaks, frcoefs, hinv, frnorm)
            w0, w1 = u[a, 0] - u[b, 0], u[a, 1] - u[b, 1]
            su += m[b] * (w0 * d0 + w1 * d1) * fr
            sc += m[b] * (w0 * (L00 * d0 + L01 * d1) + w1 * (L01 * d0 + L11 * d1)) * fr
        unc[a] = su
        cor[a] = sc


DRHO = int(os.environ.get("KGC_DRHO", "0"))
orig_density_rate = M.WCSPH.density_rate


def density_rate(self, state, out=None, grad_c=None, u_adv=None):
    out = orig_density_rate(self, state, out, grad_c, u_adv)
    if DRHO:
        nf = state.n_fluid
        nl = self.neighbors; k = self.kernel
        unc = np.empty(nf); cor = np.empty(nf)
        u = state.u if u_adv is None else u_adv
        kgc_drho(state.x, state.m, state.rho, u, nl.offsets, nl.indices, nf, k.breaks, k.frcoefs, self.h, unc, cor)
        out += cor - unc
    return out

MODE = int(os.environ.get("KGC", "1"))


DIFF = int(os.environ.get("DIFF", "0"))
orig_acceleration = M.WCSPH.acceleration


def acceleration(self, state, out=None, u_visc=None, grad_c=None, u_shift=None):
    nf = state.n_fluid
    if DIFF:   # the model's whole acceleration, its pressure force swapped for the corrected
        out = orig_acceleration(self, state, out, u_visc, grad_c, u_shift)
        nl, k = self.neighbors, self.kernel
        cor, unc = np.empty((nf, self.dim)), np.empty((nf, self.dim))
        kgc_acc(state.x, state.m, state.rho, state.p, nl.offsets, nl.indices, nf, k.breaks,
                k.frcoefs, self.h, cor, MODE)
        kgc_acc(state.x, state.m, state.rho, state.p, nl.offsets, nl.indices, nf, k.breaks,
                k.frcoefs, self.h, unc, 0)
        out += cor - unc
        return out
    out = np.empty((nf, self.dim)) if out is None else out
    self.update_neighbors(state)
    self.update_pressure(state, u_visc)
    nl, k = self.neighbors, self.kernel
    kgc_acc(state.x, state.m, state.rho, state.p, nl.offsets, nl.indices, nf, k.breaks,
            k.frcoefs, self.h, out, MODE)
    return out


def main() -> None:
    M.WCSPH.acceleration = acceleration
    M.WCSPH.density_rate = density_rate
    case = os.environ.get("CASE", "elliptical_drop")
    mod = importlib.import_module("sphsim.cases." + case)
    nx, out = int(sys.argv[1]), sys.argv[2]
    over = {"nx": nx, **json.loads(os.environ.get("OV", "{}"))}
    sim = run_case(case, out, overrides=over, overwrite=True, progress=False, threads=1)
    print("stop:", sim.stop_reason, sim.state.time)
    for r in mod.validate(out):
        print(r.get("validation"), "|", r.get("value"), "|", r.get("pass"))


if __name__ == "__main__":
    main()
