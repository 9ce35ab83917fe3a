"""The benchmark workloads, built the same way for every benchmark that steps them.

``build(kind, n)`` returns ``(state, model, dt, shifting)`` for

- ``taylor_green``: 2D periodic Taylor–Green, about n particles, h = 1.5 dx, Wendland C2
  (support radius 3 dx), no shifting;
- ``cavity``: the lid-driven cavity in its default (most accurate) configuration, nx = n;
- ``dam_break``, ``dam_break3d``: the 2D and the 3D dam break in their default
  configurations, nx = n across the column (in 3D three wall particles to each fluid one
  at nx = 30);
- ``box3d``: a 3D periodic box of about n particles, random velocities (standard deviation
  0.1, c0 = 10),
  h = 1.5 dx.
"""
from __future__ import annotations

import numpy as np


def build(kind: str, n: int):
    if kind == "taylor_green":
        from sphsim.cases import taylor_green as case
        from sphsim.config import resolve
        cfg = resolve(case.PARAMS, {"nx": int(round(n ** 0.5)), "h_over_dx": 1.5,
                                    "shifting": 0})
        s = case.build(cfg)
        return s.state, s.model, s.dt, None
    if kind in ("cavity", "dam_break", "dam_break3d"):   # a built-in case at its defaults,
        # but nx
        from sphsim.runner import configure
        mod, cfg = configure(kind, overrides={"nx": n})
        s = mod.build(cfg)
        return s.state, s.model, s.dt, s.shifting
    if kind == "box3d":
        from sphsim.cases import lattice
        from sphsim.eos import Tait
        from sphsim.model import WCSPH
        from sphsim.state import Kind, ParticleState
        nx = int(round(n ** (1 / 3)))
        dx = 1.0 / nx
        x = lattice([0, 0, 0], [1, 1, 1], dx)
        u = 0.1 * np.random.default_rng(0).standard_normal(x.shape)
        st = ParticleState(x=x, u=u, m=dx ** 3, rho=1.0, p=0.0, kind=Kind.FLUID)
        model = WCSPH(dim=3, h=1.5 * dx, dx=dx, eos=Tait(rho0=1, c0=10, xi=1, C=-1), nu=0.01,
                      box=[1, 1, 1], wall="lj")
        return st, model, 0.25 * 1.5 * dx / 11, None
    raise ValueError(f"unknown workload {kind!r} (taylor_green, cavity, dam_break, "
                     "dam_break3d, box3d)")
