"""The built-in cases, and what every case module shares.

Each built-in case is a module written to the case contract (:mod:`sphsim.case`): ``NAME``,
``DESCRIPTION``, ``PARAMS`` (the common ones of :func:`common_params` included),
``build(cfg) -> Setup``, and where it has a reference, ``validate(result_dir)`` and
``VALIDATIONS``. :data:`REGISTRY` maps names to modules; :func:`get` finds any case — a
built-in name, an installed package's entry point, or a path to a ``.toml`` case file or a
``.py`` module (:func:`sphsim.case.find`).

Defaults that depend on the flow's scales are ``auto`` (``None``): the case derives them from
the user's own parameters in ``build`` with :func:`auto`, which records how in
``Setup.derived["auto"]``; the run prints it.
"""
from __future__ import annotations

import math

import numpy as np

from .. import kernels as _kernels
from ..config import ConfigError, Param
from ..integrators import stable_time_step, time_step_limits
from ..case import Setup, find

__all__ = ["Setup", "REGISTRY", "get", "names", "lattice", "common_params", "auto",
           "run_options", "choose_time_step", "support_radius"]


def common_params(*, nx: int, t_end: float | None, output_interval: float | None,
                  h_over_dx: float = 1.5, wall: str | None = "adami", tait_xi: float = 1.0,
                  tait_C: float = 0.0, c0_doc: str = "10 × the flow's velocity scale"
                  ) -> list[Param]:
    """The parameters every case has, with the case's own defaults (``None``: auto, derived
    by the case from the other parameters; ``c0_doc`` says how for c0)."""
    ps = [
        Param("nx", nx, "int", "", "fluid particles across the reference length", lo=4,
              hi=100000),
        Param("t_end", t_end, "float", "s", "simulated end time", lo=0, lo_open=True,
              optional=t_end is None),
        Param("h_over_dx", h_over_dx, "float", "", "smoothing length / particle spacing",
              lo=0.5, hi=4.0),
        Param("c0", None, "float", "m/s", f"numerical sound speed (auto: {c0_doc})",
              lo=0, lo_open=True, optional=True),
        Param("k", 1.0, "float", "", "exponent of the k-family operators (§4.1)", lo=-4,
              hi=4),
        Param("kernel", _kernels.DEFAULT, "str", "", "smoothing kernel",
              choices=tuple(_kernels.names())),
        Param("output_interval", output_interval, "float", "s",
              "simulated time between output frames", lo=0, lo_open=True,
              optional=output_interval is None),
        Param("tait_xi", tait_xi, "float", "", "Tait exponent ξ", lo=1, hi=10),
        Param("tait_C", tait_C, "float", "", "Tait constant C (−1: no background pressure)",
              lo=-1, hi=100),
        Param("dt", None, "float", "s", "fixed time step (auto: the stability limit)", lo=0,
              lo_open=True, optional=True),
        Param("accept_unstable_dt", False, "bool", "",
              "run a fixed dt even above the stability limit"),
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


def auto(cfg: dict, derived: dict, key: str, value: float, how: str) -> float:
    """``cfg[key]``, or where it is ``None`` (auto), ``value`` — recorded with ``how`` (the
    derivation, in words and numbers) under ``derived["auto"][key]``."""
    if cfg.get(key) is not None:
        return cfg[key]
    derived.setdefault("auto", {})[key] = (value, how)
    return value


def run_options(cfg: dict) -> dict:
    """The run's integrator and output options from ``cfg``, as ``Setup`` keywords: the
    particle shifting (§5; ``shifting`` = its coefficient A, 0 or absent: off), the Shepard
    density filter period, the cell-order sort period and the output interval."""
    from ..shifting import Shifting
    A = cfg.get("shifting", 0.0)
    return {"shifting": Shifting(A=A) if A else None,
            "density_filter_every": int(cfg.get("density_filter", 0)),
            "reorder_every": int(cfg.get("reorder_every", 500)),
            "output_interval": cfg.get("output_interval")}


def support_radius(cfg: dict, h: float, dim: int) -> float:
    """The kernel's support radius at smoothing length h (:meth:`Kernel.radius`)."""
    return _kernels.get(cfg["kernel"], dim).radius(h)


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
    accepted). Raises ConfigError for a fixed δt above the limit unless accepted. ``model``
    (a WCSPH): adds the Lennard-Jones wall limit of its wall repulsion, if it has one.
    ``accept_unstable_dt`` in ``cfg`` runs a fixed δt above the limit."""
    kw = dict(h=h, c0=c0, u_max=u_max, nu=nu, a_max=a_max, visc_scale=visc_scale)
    if model is not None:
        kw.update(lj_D=float(model.lj_D), lj_r0=float(model.repulsion_range))
    lim = time_step_limits(**kw)
    dt, name = stable_time_step(**kw)
    if cfg.get("dt") is not None:
        if cfg["dt"] > dt * (1 + 1e-12) and not cfg.get("accept_unstable_dt"):
            raise ConfigError(f"fixed dt = {cfg['dt']:g} s exceeds the {name} stability limit "
                              f"{dt:.4g} s; use --force (accept_unstable_dt=true) to run "
                              "anyway")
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
    """Every case found by name: the built-in ones, then installed packages' entry points."""
    from ..case import names as _names
    return _names()


def get(name: str):
    """The case ``name`` as a :class:`~sphsim.case.Case` (:func:`sphsim.case.find`: also a
    path to a case file or module, or an entry point); ConfigError if unknown."""
    return find(name)
