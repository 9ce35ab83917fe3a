"""poiseuille: start-up of plane Poiseuille flow, 0 ≤ y ≤ L between fixed walls, periodic in
x, driven from rest by a uniform acceleration F in +x (Morris, Fox & Zhu 1997, §4.1).

Series solution (u_max = F L² / (8ν) at steady state):

    u(y, t) = F y (L − y) / (2ν)
              − Σ_n 4 F L² / (ν π³ (2n+1)³) sin((2n+1) π y / L) exp(−(2n+1)² π² ν t / L²)
"""
from __future__ import annotations

import math

import numpy as np

from ..config import Param
from . import common_params
from .channel import build_channel, channel_params, validate_channel

NAME = "poiseuille"
DESCRIPTION = "plane Poiseuille start-up between fixed walls, periodic in x (series solution)"
PARAMS = common_params(nx=20, t_end=None, h_over_dx=2.0, output_interval=None,
                       wall="adami", tait_xi=1.0, tait_C=0.0, c0_doc="10 F L²/(8ν)") + channel_params() + [
    Param("F", 2e-4, "float", "m/s²", "driving acceleration in +x", lo=0, lo_open=True),
]


def exact(y, t, *, nu, L, F, terms: int = 200):
    """Series solution u(y, t) (see the module docstring)."""
    y = np.asarray(y, dtype=float)
    u = F * y * (L - y) / (2 * nu)
    for n in range(terms):
        k = 2 * n + 1
        u = u - 4 * F * L * L / (nu * math.pi ** 3 * k ** 3) * np.sin(k * math.pi * y / L) \
            * math.exp(-k * k * math.pi ** 2 * nu * t / (L * L))
    return u


def u_max(cfg) -> float:
    return cfg["F"] * cfg["L"] ** 2 / (8 * cfg["nu"])


def build(cfg):
    s = build_channel(cfg, u_ref=u_max(cfg), u_ref_how="u_max = F L²/(8ν)",
                      body=(cfg["F"], 0.0), top_velocity=0.0)
    s.reference = lambda y, t: exact(y, t, nu=cfg["nu"], L=cfg["L"], F=cfg["F"])
    return s


def validate(result_dir, *, stream=None) -> list[dict]:
    """Every frame with 0 < t against the series solution (Morris et al. 1997)."""
    return validate_channel(result_dir, NAME, exact, u_max, "F", stream=stream)


VALIDATIONS = {"poiseuille": {"nx": 20, "output_interval": 0.0225}}
