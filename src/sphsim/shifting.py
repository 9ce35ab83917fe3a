"""Particle shifting: particles move with a transport velocity ũ = u + δu, δu down the
gradient of particle concentration.

Lind, Xu, Stansby & Rogers (2012), *J. Comput. Phys.* 231:1499 (after Xu, Stansby &
Laurence 2009) shift particles by δx_a = −D ∇C_a after each step, D = A h |u|max δt,
∇C_a = G{1}_a = Σ_b V_b w'_ab e_ab (§4). That is a drift with the shifting velocity

    δu_a = −A h |u|max ∇C_a                                                     (Fickian)

(independent of δt), which drives the particle arrangement towards uniformity: it removes
the clumping and streamline-aligned voids that a weakly compressible flow develops, and with
them most of the noise that a background pressure feeds on. Adami, Hu & Adams (2013),
*J. Comput. Phys.* 241:292, reach the same end with a background pressure p_b that acts on
the transport velocity only: their ũ_a = u_a + (δt/2)(−p_b/m_a) Σ_b (V_a² + V_b²) ∇_a w_ab
is, for equal volumes, δu_a = −(p_b δt / ρ_a) ∇C_a — the same law with A h |u|max replaced
by p_b δt/ρ_a (with p_b = ρ0 c0² and δt = ¼ h/c0, about ¼ c0 h).

How the integrator uses δu (:class:`~sphsim.integrators.StormerVerlet`): the drifts move
fluid particles with ũ, and the density rate is that of ũ (dρ/dt = −ρ D~^k{ũ}): particle
masses are fixed, so mass moves with the particles and the density must follow them. A shift
that the density does not see (Lind et al.'s post-step displacement without a Taylor
correction) accumulates: in the lid-driven cavity the continuity density then drifts about
1 % per 2 L/U above the summation density of the same particles. δu is evaluated from
G{1} at the mid-step positions, in the force sweep. Optionally (``WCSPH.transport_stress``)
the momentum equation carries Adami et al.'s stress (1/ρ)∇·(ρ u ⊗ δu), the part of the
advection by ũ − u that a particle moving with ũ must account for. Its completion to
(δu·∇)u, with −u ∇·δu after Zhang, Hu & Adams (2017), is not offered: it is the less
accurate of the two in the cavity at Re = 1000. In the cavity the error is least for
A ≈ 0.5–1 (docs/cavity_validation.md). Shifting moves particles without forces: linear
momentum is untouched, but exact angular-momentum and energy conservation and time
reversibility are lost, which is why it is an option (off for those tests). Wall particles are neighbours in ∇C, so a fluid particle at a wall is not drawn
into it. Not for free surfaces (the shift there needs its normal component removed; not
implemented).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Shifting"]


@dataclass(frozen=True, kw_only=True)
class Shifting:
    """Fickian particle shifting with coefficient A (Lind et al. 2012 use A = 2)."""

    A: float = 2.0

    def velocity(self, grad_c: np.ndarray, *, h: float, u_max: float, dt: float,
                 rho: np.ndarray | None = None, out: np.ndarray | None = None):
        """δu (n_fluid, d) = −A h |u|max ∇C (into ``out`` if given: no temporary)."""
        return np.multiply(grad_c, -self.A * h * u_max, out=out)

    def displacement(self, grad_c: np.ndarray, *, h: float, u_max: float, dt: float):
        """δx = δu δt (n_fluid, d), the displacement over one step."""
        return self.velocity(grad_c, h=h, u_max=u_max, dt=dt) * dt
