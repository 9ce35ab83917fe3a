"""The particle state: one struct-of-arrays for fluid and wall particles.

Arrays (N particles, d dimensions; SI or any consistent units):

=========  ========  ==================================================================
name       shape     meaning
=========  ========  ==================================================================
``x``      (N, d)    position; periodic coordinates kept in [0, L)
``u``      (N, d)    velocity; for wall particles the wall's prescribed velocity
``m``      (N,)      mass (per unit depth in 2D: m = ρ0 dx²)
``rho``    (N,)      density
``p``      (N,)      pressure
``kind``   (N,)      :class:`Kind` (int8): 0 = fluid, other values = wall kinds
=========  ========  ==================================================================

Invariant: fluid particles come first (indices [0, n_fluid)), then the walls; sweeps loop
over the fluid range and read walls as neighbours. Wall particles never move: their ``u``
is the surface velocity of the wall (zero, or a lid's), which is what they carry into the
density rate and the dissipative force (the method, §2).

``extra`` holds further per-run arrays that travel with the state (checkpointed with it):
the integrator's carried rates, the neighbour list's reference positions, wall geometry,
and, once :meth:`ParticleState.reorder_fluid` has permuted the fluid, ``extra['id']``
(int64, N): each row's index in the original order, in which outputs are written.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["Kind", "ParticleState"]


class Kind(IntEnum):
    """Particle kinds stored in ``ParticleState.kind``."""

    FLUID = 0
    WALL = 1


def _own(a, shape, dtype):
    """A writeable, C-contiguous array of the given shape (a copy unless already one)."""
    a = np.asarray(a, dtype=dtype)
    if shape is not None and a.shape != shape:
        a = np.broadcast_to(a, shape)
    if not (a.flags.c_contiguous and a.flags.writeable and a.flags.owndata):
        a = np.array(a, dtype=dtype, order="C", copy=True)
    return a


@dataclass
class ParticleState:
    """Fluid and wall particles, fluid first (see the module docstring)."""

    x: np.ndarray
    u: np.ndarray
    m: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    kind: np.ndarray
    time: float = 0.0
    step: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.x = _own(self.x, None, np.float64)
        n, d = self.x.shape
        self.u = _own(self.u, (n, d), np.float64)
        self.m = _own(self.m, (n,), np.float64)
        self.rho = _own(self.rho, (n,), np.float64)
        self.p = _own(self.p, (n,), np.float64)
        self.kind = _own(self.kind, (n,), np.int8)
        if d not in (2, 3):
            raise ValueError(f"positions must be 2D or 3D, got shape {self.x.shape}")
        fluid = self.kind == Kind.FLUID
        nf = int(fluid.sum())
        if not np.all(fluid[:nf]):
            raise ValueError("fluid particles must come first (use ParticleState.concat)")
        self._nf = (self.kind, nf)

    @property
    def n(self) -> int:
        return self.x.shape[0]

    @property
    def dim(self) -> int:
        return self.x.shape[1]

    @property
    def n_fluid(self) -> int:
        """Number of fluid particles (counted once per ``kind`` array: the kinds of a
        state's particles do not change in place)."""
        kind, nf = self._nf
        if kind is not self.kind:
            nf = int(np.count_nonzero(self.kind == Kind.FLUID))
            self._nf = (self.kind, nf)
        return nf

    @property
    def fluid(self) -> slice:
        return slice(0, self.n_fluid)

    def reorder_fluid(self, order: np.ndarray) -> None:
        """Permute the fluid rows in place: row i becomes the old row ``order[i]``
        (``order`` a permutation of 0 … n_fluid − 1; walls keep their rows).

        Every per-particle array moves with it: x, u, m, rho, p and each ``extra`` array
        whose first axis is N or n_fluid. ``extra['id']`` (created here on the first call)
        keeps each row's original index, so outputs can be written in the original order
        (:class:`~sphsim.io.ResultWriter` does). Nothing of the physics depends on the
        order but the order of the sums (round-off)."""
        nf = self.n_fluid
        order = np.asarray(order, dtype=np.int64)
        if order.shape != (nf,) or not np.array_equal(np.sort(order), np.arange(nf)):
            raise ValueError(f"order must be a permutation of the {nf} fluid rows")
        if "id" not in self.extra:
            self.extra["id"] = np.arange(self.n, dtype=np.int64)
        n = self.n
        for name in ("x", "u", "m", "rho", "p"):
            a = getattr(self, name)
            a[:nf] = a[order]
        for k, a in self.extra.items():
            if isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] in (n, nf):
                a[:nf] = a[order]

    def copy(self) -> "ParticleState":
        return ParticleState(x=self.x.copy(), u=self.u.copy(), m=self.m.copy(),
                             rho=self.rho.copy(), p=self.p.copy(), kind=self.kind.copy(),
                             time=self.time, step=self.step,
                             extra={k: np.copy(v) for k, v in self.extra.items()})

    @staticmethod
    def concat(*parts: "ParticleState") -> "ParticleState":
        """Join states, reordering so that fluid particles come first (stable)."""
        cat = {f: np.concatenate([getattr(s, f) for s in parts])
               for f in ("x", "u", "m", "rho", "p", "kind")}
        order = np.argsort(cat["kind"] != Kind.FLUID, kind="stable")
        return ParticleState(**{f: v[order] for f, v in cat.items()})

    @staticmethod
    def block(x, *, m, rho, kind=Kind.FLUID, u=0.0, p=0.0) -> "ParticleState":
        """A block of particles of one kind, with broadcast scalar or per-particle values."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        return ParticleState(x=x, u=u, m=m, rho=rho, p=p, kind=np.int8(kind))
