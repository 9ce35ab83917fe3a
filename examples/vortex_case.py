"""vortex: a Lamb–Oseen vortex in a periodic box."""
import math
import numpy as np

from sphsim.case import Setup
from sphsim.cases import auto, choose_time_step, common_params, lattice, run_options
from sphsim.config import Param
from sphsim.eos import Tait
from sphsim.model import WCSPH
from sphsim.state import Kind, ParticleState

NAME = "vortex"
DESCRIPTION = "a Lamb–Oseen vortex in a periodic unit box"
PARAMS = common_params(nx=40, t_end=1.0, output_interval=0.05, wall=None) + [
    Param("Gamma", 1.0, "float", "m²/s", "circulation", lo=0, lo_open=True),
    Param("nu", 1e-3, "float", "m²/s", "kinematic viscosity", lo=0, lo_open=True),
]


def build(cfg):
    dx = 1.0 / cfg["nx"]
    h = cfg["h_over_dx"] * dx
    derived = {"dx": dx, "h": h}
    x = lattice([0, 0], [1, 1], dx)
    r = x - 0.5
    r2 = np.sum(r * r, axis=1) + 1e-12
    core = 0.1
    ut = cfg["Gamma"] / (2 * math.pi) / np.sqrt(r2) * (1 - np.exp(-r2 / core ** 2))
    u = np.stack([-ut * r[:, 1], ut * r[:, 0]], 1) / np.sqrt(r2)[:, None]
    U = float(np.abs(ut).max())
    c0 = auto(cfg, derived, "c0", 10 * U, f"10 × the peak speed {U:.3g} m/s")
    eos = Tait(rho0=1.0, c0=c0, xi=1.0, C=-1.0)
    state = ParticleState(x=x, u=u, m=dx * dx, rho=1.0, p=eos.background, kind=Kind.FLUID)
    model = WCSPH(dim=2, h=h, dx=dx, eos=eos, nu=cfg["nu"], box=[1.0, 1.0], wall="lj")
    dt, limit, lims = choose_time_step(cfg, h=h, c0=c0, u_max=U, nu=cfg["nu"], a_max=0.0,
                                       visc_scale=model.visc_scale)
    derived["dt_limits"] = lims
    return Setup(state=state, model=model, dt=dt, dt_limit=limit, t_end=cfg["t_end"],
                 derived=derived, **run_options(cfg))
