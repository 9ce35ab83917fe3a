"""§1 Kernels: w_h^(k)(r) = f^(k)(q) / h^(d+k), q = |r| / h.

A kernel is data, not code: its shape function f(q) is a piecewise polynomial in q,
stored as a table of break points and coefficients. The same table is evaluated by the
vectorised NumPy methods of :class:`Kernel` (``w``, ``dwdr``, ``w_k``) and by the scalar
Numba functions :func:`eval_f` / :func:`eval_df` used inside the neighbour sweeps, so a new
kernel needs no new compiled code: register its pieces and its normalisation.

Registered kernels (support radius in units of h):

- ``wendland_c2`` (default, support 2): f = α_d (1 − q/2)^4 (1 + 2q), α_2 = 7/(4π),
  α_3 = 21/(16π) (§1; Wendland 1995, Dehnen & Aly 2012).
- ``wendland_c4`` (support 2): f = α_d (1 − q/2)^6 (1 + 3q + 35 q²/12), α_2 = 9/(4π),
  α_3 = 495/(256π) (Dehnen & Aly 2012, with H = 2h).
- ``cubic_spline`` (support 2): the M4 spline of Monaghan & Lattanzio (1985),
  α_2 = 10/(7π), α_3 = 1/π.
- ``quintic_spline`` (support 3): the M6 spline of Morris et al. (1997),
  α_2 = 7/(478π), α_3 = 1/(120π) … checked by quadrature in the tests.

Shapes: ``r`` any array shape, ``h`` scalar; results have the shape of ``r``.
Units: w has units of 1/length^d, dw/dr of 1/length^(d+1).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numba import njit
from numpy.polynomial import Polynomial as P

__all__ = ["Kernel", "get", "names", "register", "eval_f", "eval_df", "eval_fr",
           "eval_fr_select", "eval_f_select", "DEFAULT"]

DEFAULT = "wendland_c2"


@njit(cache=True, inline="always")
def _eval_table(q, breaks, coefs):
    """Piecewise polynomial at q: coefs[i] (ascending powers) on [breaks[i], breaks[i+1]).

    The piece is found first and evaluated after the search loop: written with the Horner
    loop and a ``return`` inside the search loop, Numba's code takes 45–50 ns an evaluation
    on the tables here (passed as arrays) against 6–10 ns in this form."""
    npiece = coefs.shape[0]
    i = _piece(q, breaks, npiece)
    if i == npiece:
        return 0.0
    ncoef = coefs.shape[1]
    v = coefs[i, ncoef - 1]
    for j in range(ncoef - 2, -1, -1):
        v = v * q + coefs[i, j]
    return v


@njit(cache=True, inline="always")
def _piece(q, breaks, npiece):
    """The first piece i with q < breaks[i + 1]; npiece beyond the support (or for NaN)."""
    i = 0
    while i < npiece and not q < breaks[i + 1]:
        i += 1
    return i


@njit(cache=True, inline="always")
def eval_f(q, breaks, coefs):
    """f(q) for a kernel table (Numba-callable); 0 beyond the support."""
    return _eval_table(q, breaks, coefs)


@njit(cache=True, inline="always")
def eval_df(q, breaks, dcoefs):
    """f'(q) for a kernel table (Numba-callable); 0 beyond the support."""
    return _eval_table(q, breaks, dcoefs)


@njit(cache=True, inline="always")
def eval_fr(q, breaks, frcoefs):
    """f'(q)/q for a kernel table (Numba-callable); 0 beyond the support.

    ``frcoefs[i, 0]`` is the coefficient of 1/q on piece i (zero on pieces that contain
    q = 0, where f'(0) = 0), ``frcoefs[i, 1:]`` the polynomial f'(q)/q − c/q in ascending
    powers. So w'(r)/r = eval_fr(r/h)/h^(d+2) costs no division where c = 0 (Wendland).
    """
    npiece = frcoefs.shape[0]
    i = _piece(q, breaks, npiece)
    if i == npiece:
        return 0.0
    return _fr_piece(q, frcoefs, i)


@njit(cache=True, inline="always")
def _fr_piece(q, frcoefs, i):
    """Piece i of the f'(q)/q table at q: Horner in q, then the 1/q term if it has one."""
    ncoef = frcoefs.shape[1]
    v = frcoefs[i, ncoef - 1]
    for j in range(ncoef - 2, 0, -1):
        v = v * q + frcoefs[i, j]
    c = frcoefs[i, 0]
    if c != 0.0:
        v += c / q
    return v


@njit(cache=True, inline="always")
def eval_fr_select(q, breaks, frcoefs):
    """f'(q)/q as :func:`eval_fr`, bit for bit, evaluated without a branch: every piece's
    polynomial is computed and the one whose interval holds q is selected (0 beyond the
    support). With the table a compile-time constant (the solver's sweep captures it), the
    loops unroll, pieces without a 1/q term skip its division, and the neighbour loop that
    calls this vectorises (see docs/performance.md)."""
    v = 0.0
    for i in range(frcoefs.shape[0]):
        w = _fr_piece(q, frcoefs, i)
        if q >= breaks[i] and q < breaks[i + 1]:
            v = w
    return v


@njit(cache=True, inline="always")
def eval_f_select(q, breaks, coefs):
    """f(q) as :func:`eval_f`, bit for bit (the same Horner sums), evaluated without a
    branch: every piece's polynomial is computed and the one whose interval holds q is
    selected (0 beyond the support). For a table that is a compile-time constant."""
    ncoef = coefs.shape[1]
    v = 0.0
    for i in range(coefs.shape[0]):
        w = coefs[i, ncoef - 1]
        for j in range(ncoef - 2, -1, -1):
            w = w * q + coefs[i, j]
        if q >= breaks[i] and q < breaks[i + 1]:
            v = w
    return v


def _fr_table(dtable: np.ndarray) -> np.ndarray:
    """From f' coefficients (c0, c1, ...) to (c0 [of 1/q], c1, c2, ...) of f'/q."""
    out = np.zeros((dtable.shape[0], dtable.shape[1]))
    out[:, 0] = dtable[:, 0]
    out[:, 1:] = dtable[:, 1:]
    # trim columns that are zero on every piece (keeps Horner short)
    last = max(1, int(np.max(np.nonzero(np.any(out != 0, axis=0))[0])))
    return np.ascontiguousarray(out[:, : last + 1])


def _table(pieces: list[P], breaks: list[float], order: int) -> np.ndarray:
    polys = [p.deriv(order) if order else p for p in pieces]
    ncoef = max(len(p.coef) for p in pieces)
    out = np.zeros((len(polys), ncoef))
    for i, p in enumerate(polys):
        out[i, : len(p.coef)] = p.coef
    return out


@dataclass(frozen=True)
class Kernel:
    """A radial SPH kernel w_h(r) = f(r/h) / h^d in ``dim`` dimensions (§1).

    Attributes
    ----------
    name, dim : registry name and space dimension.
    support : support radius in units of h (w = 0 for r ≥ support·h).
    breaks : (npiece+1,) break points in q; piece i is [breaks[i], breaks[i+1]).
    coefs, dcoefs : (npiece, ncoef) ascending polynomial coefficients of f and f'
    frcoefs : the table of f'(q)/q for :func:`eval_fr` (used by the solver's sweep)
        (normalisation included) — the arguments of :func:`eval_f` / :func:`eval_df`.
    nonnegative : whether f ≥ 0 everywhere (true for all registered kernels).
    h_over_dx : (lo, hi) range of h/dx for which the kernel is supported by the solver
        (too small: too few neighbours; too large: pairing instability or waste).
    """

    name: str
    dim: int
    support: float
    breaks: np.ndarray
    coefs: np.ndarray
    dcoefs: np.ndarray
    frcoefs: np.ndarray
    pieces: tuple = field(repr=False)
    nonnegative: bool = True
    h_over_dx: tuple[float, float] = (1.0, 3.0)

    def f(self, q, order: int = 0):
        """f^(order)(q), vectorised; zero for q ≥ support."""
        q = np.asarray(q, dtype=float)
        out = np.zeros_like(q)
        b = self.breaks
        for i, p in enumerate(self.pieces):
            pk = p.deriv(order) if order else p
            sel = (q >= b[i]) & (q < b[i + 1])
            out[sel] = pk(q[sel])
        return out

    def w_k(self, r, h: float, k: int = 0):
        """w_h^(k)(r) = f^(k)(r/h) / h^(d+k) (§1)."""
        r = np.abs(np.asarray(r, dtype=float))
        out = self.f(r / h, k) / h ** (self.dim + k)
        # the cutoff is r ≥ support·h, as in the sweeps (r/h can round to just below support)
        out[r >= self.radius(h)] = 0.0
        return out

    def w(self, r, h: float):
        """Kernel value w_h(r)."""
        return self.w_k(r, h, 0)

    def dwdr(self, r, h: float):
        """Radial derivative w'_h(r) = f'(r/h) / h^(d+1) (≤ 0 for the registered kernels)."""
        return self.w_k(r, h, 1)

    def radius(self, h: float) -> float:
        """Support radius in length units."""
        return self.support * h


_REGISTRY: dict[str, dict] = {}


def register(name: str, *, pieces: list[P], breaks: list[float], alpha: dict[int, float],
             h_over_dx: tuple[float, float] = (1.0, 3.0), nonnegative: bool = True) -> None:
    """Register a piecewise-polynomial kernel shape f(q)/α_d and its normalisations α_d."""
    _REGISTRY[name] = dict(pieces=pieces, breaks=breaks, alpha=alpha, h_over_dx=h_over_dx,
                           nonnegative=nonnegative)


_CACHE: dict[tuple[str, int], Kernel] = {}


def get(name: str = DEFAULT, dim: int = 2) -> Kernel:
    """The kernel ``name`` in ``dim`` dimensions, e.g. ``get("wendland_c2", dim=2)``."""
    if isinstance(name, Kernel):
        if name.dim != dim:
            raise ValueError(f"kernel {name.name!r} is {name.dim}D, {dim}D requested")
        return name
    key = (name, dim)
    if key in _CACHE:
        return _CACHE[key]
    if name not in _REGISTRY:
        raise KeyError(f"unknown kernel {name!r}; registered: {', '.join(names())}")
    spec = _REGISTRY[name]
    if dim not in spec["alpha"]:
        raise ValueError(f"kernel {name!r} has no normalisation in {dim}D")
    a = spec["alpha"][dim]
    pieces = [a * p for p in spec["pieces"]]
    breaks = np.asarray(spec["breaks"], dtype=float)
    k = Kernel(name=name, dim=dim, support=float(breaks[-1]), breaks=breaks,
               coefs=_table(pieces, spec["breaks"], 0), dcoefs=_table(pieces, spec["breaks"], 1),
               frcoefs=_fr_table(_table(pieces, spec["breaks"], 1)),
               pieces=tuple(pieces), nonnegative=spec["nonnegative"], h_over_dx=spec["h_over_dx"])
    _CACHE[key] = k
    return k


def names() -> list[str]:
    """Registered kernel names."""
    return sorted(_REGISTRY)


_q = P([0.0, 1.0])
_pi = math.pi

register("wendland_c2", pieces=[(1 - _q / 2) ** 4 * (1 + 2 * _q)], breaks=[0.0, 2.0],
         alpha={2: 7 / (4 * _pi), 3: 21 / (16 * _pi)}, h_over_dx=(1.0, 3.0))
register("wendland_c4", pieces=[(1 - _q / 2) ** 6 * (1 + 3 * _q + 35 / 12 * _q ** 2)],
         breaks=[0.0, 2.0], alpha={2: 9 / (4 * _pi), 3: 495 / (256 * _pi)}, h_over_dx=(1.0, 3.0))
register("cubic_spline", pieces=[1 - 1.5 * _q ** 2 + 0.75 * _q ** 3, 0.25 * (2 - _q) ** 3],
         breaks=[0.0, 1.0, 2.0], alpha={2: 10 / (7 * _pi), 3: 1 / _pi}, h_over_dx=(1.0, 1.6))
register("quintic_spline",
         pieces=[(3 - _q) ** 5 - 6 * (2 - _q) ** 5 + 15 * (1 - _q) ** 5,
                 (3 - _q) ** 5 - 6 * (2 - _q) ** 5, (3 - _q) ** 5],
         breaks=[0.0, 1.0, 2.0, 3.0], alpha={2: 7 / (478 * _pi), 3: 1 / (120 * _pi)},
         h_over_dx=(0.9, 1.6))
