"""Prescribed motion of solids: translation and rotation from named motion laws.

A :class:`SolidMotion` moves a set of wall particles rigidly — translated by a displacement
s(t), or rotated by an angle θ(t) about a centre (and, in 3D, an axis) — and gives them the
velocity of that motion: ṡ(t), or ω × (x − c). The wall particles carry it into the
continuity equation, the viscous sum and the wall model (§2: walls enter every sum with their
own velocity), so a moving solid pushes, drags and is seen by the fluid exactly as a wall at
rest is. The integrator (:class:`~sphsim.integrators.StormerVerlet`) places the solids at
each time it evaluates the fluid's rates: mid-step for the force, end of step for the
density rate (§3).

A solid that slides along itself — a belt, the lid of a cavity — has a surface velocity but
no displacement: ``displace=False`` keeps its particles where they are and sets only their
velocity (for a plane wall moving in its own plane this is exact, the wall being the same
set of points at every time).

Motion laws (registry :data:`LAWS`, looked up by name; each gives the displacement (or
angle) and its rate at time t):

``constant``        velocity v: s = v t, ṡ = v
``sinusoid``        s = A sin(2π t / T + φ), ṡ = (2π/T) A cos(2π t / T + φ); with a
                    ``duration``, held at its value from then on (stop it where ṡ = 0,
                    at t = (n + ¼) T for φ = 0, for a stop without a jump in velocity)
``ramped_sinusoid`` the sinusoid times a ramp r(t) = (1 − cos(π t / t_ramp)) / 2 for
                    t < t_ramp, 1 after (smooth start: no impulsive acceleration)
``table``           piecewise-linear s(t) through the rows (t, s₁ … s_d) of a CSV file; ṡ is
                    the slope of the current segment; constant before the first and after
                    the last row
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .config import ConfigError

__all__ = ["MotionLaw", "Constant", "Sinusoid", "RampedSinusoid", "Table", "LAWS",
           "make_law", "SolidMotion"]


class MotionLaw:
    """s(t) and ṡ(t): a displacement (vector) or an angle (scalar, radians)."""

    name = "base"

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


class Constant(MotionLaw):
    """Constant rate ``velocity`` (a vector, or an angular velocity)."""

    name = "constant"

    def __init__(self, *, velocity):
        self.v = np.atleast_1d(np.asarray(velocity, dtype=float))

    def __call__(self, t):
        return self.v * t, self.v.copy()


class Sinusoid(MotionLaw):
    """s = A sin(2π t / T + φ): ``amplitude`` A (vector or angle), ``period`` T, ``phase`` φ."""

    name = "sinusoid"

    def __init__(self, *, amplitude, period: float, phase: float = 0.0, duration=None):
        self.A = np.atleast_1d(np.asarray(amplitude, dtype=float))
        if not period > 0:
            raise ConfigError(f"motion law '{self.name}' needs a positive period, got "
                              f"{period!r}")
        if duration is not None and not duration > 0:
            raise ConfigError(f"motion law '{self.name}' needs a positive duration, got "
                              f"{duration!r}")
        self.w = 2.0 * math.pi / float(period)
        self.phase = float(phase)
        self.duration = None if duration is None else float(duration)

    def _wave(self, t):
        arg = self.w * t + self.phase
        return self.A * math.sin(arg), self.A * (self.w * math.cos(arg))

    def __call__(self, t):
        if self.duration is not None and t > self.duration:
            s, _ = self(self.duration)
            return s, np.zeros_like(s)
        return self._wave(t)


class RampedSinusoid(Sinusoid):
    """The sinusoid times (1 − cos(π t / ``ramp``)) / 2 until t = ``ramp``, then 1."""

    name = "ramped_sinusoid"

    def __init__(self, *, amplitude, period: float, ramp: float, phase: float = 0.0,
                 duration=None):
        super().__init__(amplitude=amplitude, period=period, phase=phase, duration=duration)
        if not ramp > 0:
            raise ConfigError(f"motion law 'ramped_sinusoid' needs a positive ramp time, got "
                              f"{ramp!r}")
        self.ramp = float(ramp)

    def _wave(self, t):
        s, v = super()._wave(t)
        if t >= self.ramp:
            return s, v
        r = 0.5 * (1.0 - math.cos(math.pi * t / self.ramp))
        dr = 0.5 * math.pi / self.ramp * math.sin(math.pi * t / self.ramp)
        return r * s, r * v + dr * s


class Table(MotionLaw):
    """Piecewise-linear s(t) through ``times`` (increasing) and ``values`` (rows), or the
    rows of a CSV ``file`` (a header line, then t, s₁, …, s_d)."""

    name = "table"

    def __init__(self, *, times=None, values=None, file=None):
        if file is not None:
            times, values = self._read(Path(file))
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if t.ndim != 1 or t.size < 2 or v.shape[0] != t.size:
            raise ConfigError("motion table needs at least two rows of (t, s)")
        if np.any(np.diff(t) <= 0):
            raise ConfigError("motion table times must increase strictly")
        self.t, self.v = t, v

    @staticmethod
    def _read(path: Path):
        try:
            text = path.read_text()
        except OSError:
            raise ConfigError(f"motion table '{path}' cannot be read") from None
        rows = [r for r in csv.reader(line for line in text.splitlines()
                                      if line.strip() and not line.startswith("#"))]
        try:
            data = np.array([[float(c) for c in r] for r in rows[1:]])
        except ValueError:
            raise ConfigError(f"motion table '{path}': every row after the header must be "
                              "numbers (t, s1, ..., sd)") from None
        if data.ndim != 2 or data.shape[1] < 2:
            raise ConfigError(f"motion table '{path}' needs columns t, s1[, s2, s3]")
        return data[:, 0], data[:, 1:]

    def __call__(self, t):
        t_, v_ = self.t, self.v
        if t <= t_[0]:
            return v_[0].copy(), np.zeros(v_.shape[1])
        if t >= t_[-1]:
            return v_[-1].copy(), np.zeros(v_.shape[1])
        i = int(np.searchsorted(t_, t, side="right")) - 1
        slope = (v_[i + 1] - v_[i]) / (t_[i + 1] - t_[i])
        return v_[i] + slope * (t - t_[i]), slope


LAWS = {c.name: c for c in (Constant, Sinusoid, RampedSinusoid, Table)}


def make_law(name: str, **params) -> MotionLaw:
    """A motion law by name (:data:`LAWS`) with its parameters; ConfigError naming what is
    wrong otherwise."""
    if name not in LAWS:
        raise ConfigError(f"unknown motion law '{name}' (known: {', '.join(LAWS)})")
    try:
        return LAWS[name](**params)
    except TypeError as e:
        raise ConfigError(f"motion law '{name}': {e}".replace("__init__() ", "")) from None


def _rotation(theta, axis):
    """The rotation matrix by ``theta`` (2D), or about the unit ``axis`` (3D, Rodrigues)."""
    c, s = math.cos(theta), math.sin(theta)
    if axis is None:
        return np.array([[c, -s], [s, c]])
    k = axis
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


class SolidMotion:
    """The rigid, prescribed motion of the wall particles ``indices`` of a state.

    ``kind``: ``"translation"`` (the law gives the displacement, a d-vector) or
    ``"rotation"`` (the law gives the angle; about ``centre``, and in 3D about ``axis``).
    ``displace``: move the particles (default) or only give them the motion's velocity (a
    surface sliding along itself). ``x0``: the particles' positions at s = 0 (default: their
    positions now). Wall normals in ``state.extra["wall_normal"]`` turn with a rotation."""

    def __init__(self, indices, law: MotionLaw, *, kind: str = "translation", centre=None,
                 axis=None, displace: bool = True, name: str = "solid", x0=None):
        if kind not in ("translation", "rotation"):
            raise ConfigError(f"motion of '{name}': kind must be translation or rotation, got "
                              f"{kind!r}")
        self.indices = np.array(indices, dtype=np.int64)   # its own copy
        self.law = law
        self.kind = kind
        self.name = name
        self.displace = bool(displace)
        self.centre = None if centre is None else np.asarray(centre, dtype=float)
        self.axis = None
        if axis is not None:
            a = np.asarray(axis, dtype=float)
            self.axis = a / np.linalg.norm(a)
        if kind == "rotation" and self.centre is None:
            raise ConfigError(f"rotation of '{name}' needs a centre")
        self.x0 = None if x0 is None else np.array(x0, dtype=float)
        self.n0 = None

    def bind(self, state) -> None:
        """Take the particles' reference positions (and normals) from ``state`` if not given
        or bound already: bind to the set-up's state, the positions at s = 0 (a resumed run
        binds before its state is replaced by the checkpoint's, whose solids have moved)."""
        if self.x0 is None:
            self.x0 = state.x[self.indices].copy()
        d = state.dim
        if self.kind == "rotation" and d == 3 and self.axis is None:
            raise ConfigError(f"rotation of '{self.name}' in 3D needs an axis")
        if self.kind == "translation":
            s, _ = self.law(0.0)
            if s.size != d:
                raise ConfigError(f"translation of '{self.name}' needs a {d}-component "
                                  f"motion, its law gives {s.size}")
        nrm = state.extra.get("wall_normal")
        if nrm is not None and self.kind == "rotation" and self.n0 is None:
            self.n0 = nrm[self.indices].copy()

    def apply(self, state, t: float, rows=None, which=None) -> None:
        """Place the particles at time ``t`` and give them the motion's velocity.

        ``rows``, ``which``: place only the state's rows ``rows``, which hold the solid's
        particles ``which`` (positions in ``indices``) — a rank's share of the solid
        (:mod:`sphsim.parallel`); default all, at ``indices``. Each particle gets the same
        values either way: the rotation is evaluated over the whole solid and then taken
        at ``which`` (a matrix product's rounding may depend on how many rows it has), the
        rest is element-wise."""
        if self.x0 is None:
            if rows is not None:
                raise ValueError(f"motion of '{self.name}' must be bound to the whole state "
                                 "before a part of it is placed")
            self.bind(state)
        idx = self.indices if rows is None else rows
        sel = slice(None) if which is None else which
        s, v = self.law(t)
        if self.kind == "translation":
            if self.displace:
                state.x[idx] = self.x0[sel] + s
            state.u[idx] = v
            return
        theta, omega = float(s[0]), float(v[0])
        c = self.centre
        if self.displace:
            R = _rotation(theta, self.axis)
            state.x[idx] = (c + (self.x0 - c) @ R.T)[sel]
            if self.n0 is not None:
                state.extra["wall_normal"][idx] = (self.n0 @ R.T)[sel]
        r = state.x[idx] - c
        if self.axis is None:
            state.u[idx, 0] = -omega * r[:, 1]
            state.u[idx, 1] = omega * r[:, 0]
        else:
            state.u[idx] = omega * np.cross(self.axis, r)

    def to_body(self, x: np.ndarray, t: float) -> np.ndarray:
        """Points ``x`` (M, d) in the solid's own frame at time ``t`` (where its shape was
        given, at s = 0)."""
        if not self.displace:
            return x
        s, _ = self.law(t)
        if self.kind == "translation":
            return x - s
        R = _rotation(float(s[0]), self.axis)
        return self.centre + (x - self.centre) @ R     # R⁻¹ = Rᵀ, applied to rows

    @property
    def moves(self) -> bool:
        """Whether the particles change position (the neighbour list must then watch them)."""
        return self.displace
