"""Cases: each a small module with its parameters, its particles and its reference solution.

A case module defines ``NAME``, ``DESCRIPTION`` (one line), ``PARAMS`` (a list of
:class:`~sphsim.config.Param`, the common ones of :data:`COMMON` included) and
``build(cfg) -> Setup``; optionally ``reference(...)`` (the exact or published solution) and
``check(result_dir)``. :func:`get` looks a case up by name in :data:`REGISTRY`; one driver
(:mod:`sphsim.simulation`) and one CLI run every case.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .. import kernels as _kernels
from ..config import ConfigError, Param
from ..integrators import stable_time_step, time_step_limits
from ..state import ParticleState

__all__ = ["Setup", "COMMON", "REGISTRY", "get", "names", "lattice", "common_params",
           "choose_time_step"]


@dataclass
class Setup:
    """What a case's ``build`` returns: a state and a model ready to run, and how long."""

    state: ParticleState
    model: Any
    dt: float
    dt_limit: str
    t_end: float
    derived: dict = field(default_factory=dict)
    reference: Callable | None = None
    stop_criteria: list = field(default_factory=list)
    # (lo, hi) per axis where fluid must stay — the centres of the first wall layer: a fluid
    # particle beyond them has leaked through the wall; NaN = unbounded
    domain: tuple | None = None


def common_params(*, nx: int, t_end: float, c0: float, h_over_dx: float = 1.5,
                  output_interval: float, wall: str | None = "adami", tait_xi: float = 1.0,
                  tait_C: float = 0.0) -> list[Param]:
    """The parameters every case has, with the case's own defaults."""
    ps = [
        Param("nx", nx, "int", "", "fluid particles across the reference length", lo=4,
              hi=100000),
        Param("t_end", t_end, "float", "s", "simulated end time", lo=0, lo_open=True),
        Param("h_over_dx", h_over_dx, "float", "", "smoothing length / particle spacing",
              lo=0.5, hi=4.0),
        Param("c0", c0, "float", "m/s", "numerical sound speed (≈ 10 × max flow speed)",
              lo=0, lo_open=True),
        Param("k", 1.0, "float", "", "exponent of the k-family operators (§4.1)", lo=-4,
              hi=4),
        Param("kernel", _kernels.DEFAULT, "str", "", "smoothing kernel",
              choices=tuple(_kernels.names())),
        Param("output_interval", output_interval, "float", "s",
              "simulated time between output frames", lo=0, lo_open=True),
        Param("tait_xi", tait_xi, "float", "", "Tait exponent ξ", lo=1, hi=10),
        Param("tait_C", tait_C, "float", "", "Tait constant C (−1: no background pressure)",
              lo=-1, hi=100),
        Param("dt", None, "float", "s", "fixed time step (auto: the stability limit)", lo=0,
              lo_open=True, optional=True),
        Param("force", False, "bool", "", "accept a fixed dt above the stability limit"),
        Param("viscosity_correction", True, "bool", "",
              "renormalise the viscous sum by its lattice factor"),
        Param("reorder_every", 500, "int", "steps",
              "sort the fluid into cell order every n steps, for cache locality (0: never)",
              lo=0),
    ]
    if wall is not None:
        from ..walls import MODELS
        ps += [
            Param("wall", wall, "str", "", "wall model", choices=tuple(MODELS)),
            Param("lj_D", None, "float", "m²/s²", "Lennard-Jones strength (auto: ½(c0 r0/h)²)",
                  lo=0, optional=True),
            Param("lj_r0", None, "float", "m", "Lennard-Jones range (auto: wall spacing)",
                  lo=0, lo_open=True, optional=True),
        ]
    return ps


def check_kernel_range(cfg: dict, dim: int) -> None:
    """h/dx must lie in the range the kernel supports (ConfigError otherwise)."""
    kern = _kernels.get(cfg["kernel"], dim)
    lo, hi = kern.h_over_dx
    if not lo <= cfg["h_over_dx"] <= hi:
        raise ConfigError(f"parameter 'h_over_dx' = {cfg['h_over_dx']:g} is outside the range "
                          f"[{lo:g}, {hi:g}] that kernel '{kern.name}' supports")


def choose_time_step(cfg: dict, *, h: float, c0: float, u_max: float, nu: float,
                     a_max: float, visc_scale: float = 1.0, model=None
                     ) -> tuple[float, str, dict]:
    """The stable δt and its limiting term, or the fixed ``cfg['dt']`` if it is stable (or
    forced). Raises ConfigError for a fixed δt above the limit without ``force``. ``model``
    (a WCSPH): adds the Lennard-Jones wall limit of its wall repulsion, if it has one."""
    kw = dict(h=h, c0=c0, u_max=u_max, nu=nu, a_max=a_max, visc_scale=visc_scale)
    if model is not None:
        kw.update(lj_D=float(model.lj_D), lj_r0=float(model.lj_r0))
    lim = time_step_limits(**kw)
    dt, name = stable_time_step(**kw)
    if cfg.get("dt") is not None:
        if cfg["dt"] > dt * (1 + 1e-12) and not cfg.get("force"):
            raise ConfigError(f"fixed dt = {cfg['dt']:g} s exceeds the {name} stability limit "
                              f"{dt:.4g} s; use --force to run anyway")
        return float(cfg["dt"]), "fixed", lim
    return dt, name, lim


MAX_PARTICLES = 50_000_000  # ~1 KiB each while running: about what 24 GiB holds, with room


def lattice(lo, hi, dx: float) -> np.ndarray:
    """Cell-centred lattice points filling the box [lo, hi] with spacing dx (M, d).

    Raises ConfigError if the lattice would exceed :data:`MAX_PARTICLES`."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if not dx > 0:
        raise ConfigError(f"particle spacing dx must be positive, got {dx!r}")
    counts = [int(round((b - a) / dx)) for a, b in zip(lo, hi)]
    total = math.prod(max(c, 0) for c in counts)
    if total > MAX_PARTICLES:
        raise ConfigError(f"this resolution needs {total:.3g} particles, more than the "
                          f"{MAX_PARTICLES:.0e} this machine can hold; lower nx")
    axes = []
    for a, n in zip(lo, counts):
        axes.append(a + (np.arange(n) + 0.5) * dx)
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, lo.size)


REGISTRY = {
    "cavity": "sphsim.cases.cavity",
    "poiseuille": "sphsim.cases.poiseuille",
    "couette": "sphsim.cases.couette",
    "hydrostatic": "sphsim.cases.hydrostatic",
    "taylor_green": "sphsim.cases.taylor_green",
    "dam_break": "sphsim.cases.dam_break",
    "hydrostatic3d": "sphsim.cases.hydrostatic3d",
    "dam_break3d": "sphsim.cases.dam_break3d",
    "cavity3d": "sphsim.cases.cavity3d",
    "taylor_green3d": "sphsim.cases.taylor_green3d",
    "elliptical_drop": "sphsim.cases.elliptical_drop",
    "standing_wave": "sphsim.cases.standing_wave",
}


def names() -> list[str]:
    return [n for n in REGISTRY if _available(n)]


def _available(name):
    try:
        importlib.import_module(REGISTRY[name])
        return True
    except ModuleNotFoundError:
        return False


def get(name: str):
    """The case module ``name``; ConfigError with the nearest name if unknown."""
    if name not in REGISTRY or not _available(name):
        import difflib
        near = difflib.get_close_matches(name, names(), n=1, cutoff=0.5)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ConfigError(f"unknown case '{name}'{hint} (known: {', '.join(names())})")
    return importlib.import_module(REGISTRY[name])
