"""couette: start-up of plane Couette flow, 0 ≤ y ≤ L, the top wall set moving at V0 in +x at
t = 0, periodic in x, no body force (Morris, Fox & Zhu 1997, §4.1).

Series solution:

    u(y, t) = V0 y / L + Σ_{n≥1} 2 V0 (−1)^n / (n π) sin(n π y / L) exp(−n² π² ν t / L²)
"""
from __future__ import annotations

import math

import numpy as np

from ..config import Param
from . import common_params
from .channel import build_channel, channel_params, validate_channel

NAME = "couette"
DESCRIPTION = "plane Couette start-up, top wall moving, periodic in x (series solution)"
PARAMS = common_params(nx=20, t_end=None, h_over_dx=2.0, output_interval=None,
                       wall="adami", tait_xi=1.0, tait_C=0.0, c0_doc="10 V0") + channel_params() + [
    Param("V0", 2.5e-5, "float", "m/s", "velocity of the top wall", lo=0, lo_open=True),
]


def exact(y, t, *, nu, L, V0, terms: int = 400):
    """Series solution u(y, t) (see the module docstring)."""
    y = np.asarray(y, dtype=float)
    u = V0 * y / L
    for n in range(1, terms + 1):
        u = u + 2 * V0 * (-1) ** n / (n * math.pi) * np.sin(n * math.pi * y / L) \
            * math.exp(-n * n * math.pi ** 2 * nu * t / (L * L))
    return u


def build(cfg):
    s = build_channel(cfg, u_ref=cfg["V0"], u_ref_how="V0, the wall speed", body=(0.0, 0.0),
                      top_velocity=cfg["V0"])
    s.reference = lambda y, t: exact(y, t, nu=cfg["nu"], L=cfg["L"], V0=cfg["V0"])
    return s


def validate(result_dir, *, stream=None) -> list[dict]:
    """Every frame with 0 < t against the series solution (Morris et al. 1997)."""
    return validate_channel(result_dir, NAME, exact, lambda cfg: cfg["V0"], "V0", stream=stream)


VALIDATIONS = {"couette": {"nx": 20, "output_interval": 0.0225}}
