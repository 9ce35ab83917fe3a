"""dam_break: the collapse of a water column, against Martin & Moyce (1952).

A column of width a and height 2a (Martin & Moyce's n² = 2) at rest against the left wall of
a tank ``tank_width`` × a wide (default 6a: the surge front reaches Z ≈ 5.9a at T ≈ 4.4)
and 3a high, under gravity g; free surface (Tait ξ = 7, C = −1: p = 0 at the surface),
c0 = 10 √(2 g a) by default (about five times the largest speed √(2 g · 2a) of a fall
through the column height: Mach ≈ 0.2, density variations ≈ 4 %).
Walls: the seed's Lennard-Jones walls (``wall=lj``) or Adami's (``wall=adami``, the
default). The column starts at rest with the hydrostatic density.

Reference: the surge-front position Z/a against T = t √(2g/a), Martin & Moyce (1952),
a = 2.25 in (``sphsim/data/dambreak_martin_moyce1952_n2eq2_a2.25in.csv``).

The front is the largest x of the fluid connected to the column: particles are linked when
closer than 1.5 dx (a particle spacing and a half, so that a particle leaving the surface
by more than half a spacing is a droplet), and the component holding the particle nearest
the left-bottom corner is the body of water.

Density diffusion: ``density_diffusion`` (default ``fourtakas``) and ``delta`` (0.1), the
δ-SPH term of :class:`~sphsim.model.WCSPH` — Molteni & Colagrossi (2009), δ h c0 ∇²ρ, or
Fourtakas et al. (2019), the same with the hydrostatic density difference removed so that
the column at rest is not diffused out of equilibrium. Measured at nx = 40, adami walls,
as the kernel-scale pressure noise RMS(p − J^γ{p}) / (ρ0 g 2a) at T ≈ 1, 2, 3: none 0.30,
0.45, 0.55; molteni 0.031, 0.045, 0.045; fourtakas 0.031, 0.030, 0.021 — hence the default.
With LJ walls and no diffusion the run blows up (NaN at T ≈ 1.6, nx = 40).

Adami walls carry the Lennard-Jones repulsion as a backstop (``wall_backstop``, default on;
D = 5 g · 2a, Monaghan's 1994 value for a free surface of depth 2a, r0 = the wall spacing
dx): the extrapolated wall pressure holds the fluid off the wall only where the fluid's own
pressure does, and at the free-surface contact line — the surge's tip sliding along a wall,
the column's edge against the 3D tank's z walls — that pressure is about zero. Measured:
3D, nx = 16, z walls, t = 0.2: without it 2 of 4,096 fluid particles end beyond the first
wall layer (the run's leak check fires at t = 0.193), with it none, and the front's RMS
error moves from 12.9 % to 12.3 %; 2D, nx = 40: no particle beyond the first layer either
way, the front 15.2 % → 13.7 % (``make validate``). The backstop acts only on a fluid particle closer to a wall
particle than the wall spacing, closer than the fluid starts.

Accuracy of the front (Martin & Moyce a = 2.25 in, its 4 points with T ≤ 3; RMS / max
relative error, the simulation ahead at every point; measured on this code, one thread,
before the Adami walls had the backstop below):

    walls  δ-SPH      nx = 20        nx = 40        nx = 80
    adami  none       11.1 / 13.9 %  14.2 / 18.0 %
    adami  fourtakas  13.0 / 14.8 %  15.2 / 18.1 %  16.2 / 20.1 %
    adami  molteni                   15.3 / 18.1 %
    lj     none                      blows up
    lj     fourtakas   7.1 / 10.5 %  11.2 / 14.9 %  12.0 / 14.3 %
    lj     molteni                   10.8 / 13.6 %

The error grows with resolution: the coarse runs are closer to the experiment through their
numerical dissipation (the LJ walls, whose pressure is not felt by the fluid and whose
particles at half spacing make a rough floor, more so), and the converging solution stays
about 16 % ahead. It is not the sound speed (c0 doubled: 14.9 / 17.3 % at nx = 40) nor the
definition of the front (links of 1.2 or 2 dx, the one-particle film excluded, or the
fluid's edge x + dx/2 instead of the particle centre all move it by at most 1.5 %). The
front's speed after T ≈ 1.2 is close to the experiment's (dZ/dT over T = 1.2 … 2.0: 1.12
at nx = 80 against 1.05; over 2.0 … 2.55: 1.33 against 1.28): the offset is built up before
T ≈ 1.2, in the start, where Martin & Moyce's gate removal and the uncertainty in their time
origin act and which an instantaneous collapse does not model. A time shift of ΔT ≈ 0.25
… 0.29 (the simulation delayed) would bring the RMS error to 1.2 … 1.6 %; no shift is
applied, as there is no measured value behind it. Their a = 1.125 in column (same n² = 2)
differs from the a = 2.25 in one by 1–4 % at equal T: the experiment's own scale
effects are close to the issue's 5 % target. Meeting the target honestly would need a model
of the gate (its opening time and motion, not in the reference) or a reference whose start
is instantaneous.

The peer code misses it by as much. PySPH 1.0b2's own example (``dam_break_2d`` as shipped:
a = 1 m, dx = a/33, to T = 3.1), measured against the same four points by
:func:`front_error` (``python benchmarks/vs_pysph_dam_break.py``, 2026-12-15): its WCSPH
scheme (artificial viscosity α = 0.1) 13.7 % RMS (16.5 % max), its Adami–Hu–Adams scheme
12.7 % (17.1 %) with its own front (the largest x of any fluid particle), 10.5 % (12.8 %)
with this module's connected front — against sphsim's 13.7 % (Adami walls) and 10.9 % (LJ
walls) at nx = 40 (``make validate``).
"""
from __future__ import annotations

import csv
import math
from importlib import resources

import numpy as np

from ..config import ConfigError, Param
from ..eos import Tait
from ..model import WCSPH
from ..state import Kind, ParticleState
from ..walls import box_walls, get_model, layers_for
from . import (Setup, auto, check_kernel_range, choose_time_step, common_params, lattice,
               run_options, support_radius)

NAME = "dam_break"
DESCRIPTION = "collapse of a water column, surge front vs Martin & Moyce (1952)"
PARAMS = common_params(nx=25, t_end=None, h_over_dx=1.5, output_interval=None,
                       wall="adami", tait_xi=7.0, tait_C=-1.0, c0_doc="10 √(2 g a)") + [
    Param("a", 0.05715, "float", "m", "column width (2.25 in); height 2a", lo=0, lo_open=True),
    Param("g", 9.81, "float", "m/s²", "gravity (in −y)", lo=0, lo_open=True),
    Param("rho0", 1000.0, "float", "kg/m³", "reference density", lo=0, lo_open=True),
    Param("nu", 1e-6, "float", "m²/s", "kinematic viscosity (water)", lo=0),
    Param("tank_width", 6.0, "float", "a", "tank width in units of a", lo=4.0, hi=50.0),
    Param("density_diffusion", "fourtakas", "str", "",
          "δ-SPH density diffusion: none, molteni (Molteni & Colagrossi 2009) or fourtakas "
          "(Fourtakas et al. 2019, hydrostatic part removed)",
          choices=("none", "molteni", "fourtakas")),
    Param("delta", 0.1, "float", "", "δ of the density diffusion", lo=0, hi=1),
    Param("wall_backstop", True, "bool", "",
          "with Adami walls, the Lennard-Jones repulsion too (D = 5 g 2a, r0 = wall spacing)"),
]


def martin_moyce():
    """(T, Z/a) for a = 2.25 in, n² = 2 (Martin & Moyce 1952, digitised)."""
    text = resources.files("sphsim.data").joinpath(
        "dambreak_martin_moyce1952_n2eq2_a2.25in.csv").read_text()
    rows = list(csv.DictReader(l for l in text.splitlines() if not l.startswith("#")))
    return (np.array([float(r["T"]) for r in rows]),
            np.array([float(r["Z_over_a"]) for r in rows]))


def front(x: np.ndarray, dx: float) -> float:
    """Largest x of the fluid connected to the column's foot (see the module docstring)."""
    from ..neighbors import find_neighbors
    n = len(x)
    if n == 0:
        return float("nan")
    nl = find_neighbors(x, 1.5 * dx)
    start = int(np.argmin(x[:, 0] + x[:, 1]))
    seen = np.zeros(n, dtype=bool)
    seen[start] = True
    stack = [start]
    while stack:
        a = stack.pop()
        for b in nl.indices[nl.offsets[a]:nl.offsets[a + 1]]:
            if not seen[b]:
                seen[b] = True
                stack.append(int(b))
    return float(x[seen, 0].max())


def build(cfg: dict, dim: int = 2) -> Setup:
    """The dam break in ``dim`` dimensions. 3D (:mod:`~sphsim.cases.dam_break3d`): the 2D
    column extruded in z over ``depth`` × a, the z sides walls (``z_sides=walls``) or
    periodic (``z_sides=periodic``: for a flow that does not depend on z, the same as two
    free-slip walls, by symmetry)."""
    check_kernel_range(cfg, dim)
    a, g, rho0 = cfg["a"], cfg["g"], cfg["rho0"]
    dx = a / cfg["nx"]
    h = cfg["h_over_dx"] * dx
    derived = {"dx": dx, "h": h}
    c0, t_end, out_every = _scales(cfg, derived)
    eos = Tait(rho0=rho0, c0=c0, xi=cfg["tait_xi"], C=cfg["tait_C"])
    wall = get_model(cfg["wall"])
    W = cfg["tank_width"] * a
    Ht = cfg.get("tank_height", 3.0) * a
    lo, hi = [0.0, 0.0], [a, 2 * a]
    tank = [W, Ht]
    sides = [(True, True), (True, False)]
    box = None
    if dim == 3:
        nz = max(1, int(round(cfg["depth"] * cfg["nx"])))
        Dz = nz * dx
        lo, hi, tank = lo + [0.0], hi + [Dz], tank + [Dz]
        if cfg["z_sides"] == "periodic":
            sides.append("periodic")
            box = [0.0, 0.0, Dz]
        else:
            sides.append((True, True))
    x = lattice(lo, hi, dx)
    rho = eos.density(rho0 * g * (2 * a - x[:, 1]))
    fluid = ParticleState(x=x, u=0.0, m=rho * dx ** dim, rho=rho, p=eos.pressure(rho),
                          kind=Kind.FLUID)
    dxw = wall.wall_spacing * dx
    radius = support_radius(cfg, h, dim)
    walls = box_walls([0.0] * dim, tank, dxw, layers_for(radius, dxw), sides=sides,
                      rho0=rho0)
    state = ParticleState.concat(fluid, walls)
    u_ref = math.sqrt(2 * g * 2 * a)
    gvec = (0.0, -g, 0.0)[:dim]
    lj_D = cfg.get("lj_D")
    if lj_D is None and (wall.uses_lj or cfg["wall_backstop"]):
        lj_D = 5 * g * 2 * a  # Monaghan (1994): D ≈ 5 g H for a free surface of depth H
    try:
        model = WCSPH(dim=dim, h=h, dx=dx, eos=eos, nu=cfg["nu"], k=cfg["k"],
                      kernel=cfg["kernel"], wall=wall, body_acceleration=gvec, box=box,
                      lj_D=lj_D, lj_r0=cfg.get("lj_r0"),
                      viscosity_correction="isotropic" if cfg["viscosity_correction"]
                      else None,
                      density_diffusion=cfg["density_diffusion"], delta=cfg["delta"])
    except ConfigError as e:   # the periodic z depth: say which parameters set it
        if box is None:
            raise
        raise ConfigError(f"periodic depth {Dz:.4g} m too short: {e}; raise 'depth' or "
                          "'nx'") from None
    dt, limit, lims = choose_time_step(cfg, h=h, c0=c0, u_max=u_ref, nu=cfg["nu"], a_max=g,
                                       visc_scale=model.visc_scale, model=model)
    dlo = [-0.5 * dxw, -0.5 * dxw] + ([] if dim == 2 else
                                      [np.nan if box is not None else -0.5 * dxw])
    dhi = [W + 0.5 * dxw, np.nan] + ([] if dim == 2 else
                                     [np.nan if box is not None else tank[2] + 0.5 * dxw])
    derived["dt_limits"] = lims
    opts = {**run_options(cfg), "output_interval": out_every}
    return Setup(state=state, model=model, dt=dt, dt_limit=limit, t_end=t_end,
                 derived=derived, domain=(np.array(dlo), np.array(dhi)), **opts)


def _scales(cfg: dict, derived: dict) -> tuple[float, float, float]:
    """c0, t_end and the output interval, auto from Martin & Moyce's scales: the velocity
    √(2 g a) and the time unit √(a / (2 g)) of T = t √(2g/a)."""
    a, g = cfg["a"], cfg["g"]
    u = math.sqrt(2 * g * a)
    tu = math.sqrt(a / (2 * g))
    c0 = auto(cfg, derived, "c0", 10 * u, f"10 √(2 g a) = 10 × {u:.4g} m/s")
    t_end = auto(cfg, derived, "t_end", 4.6 * tu,
                 f"T = 4.6 (Martin & Moyce's front data end at T = 3.3), √(a/2g) = {tu:.4g} s")
    out = auto(cfg, derived, "output_interval", 0.1 * tu, "ΔT = 0.1, ten frames per unit of T")
    return c0, t_end, out


def front_error(T: np.ndarray, Z: np.ndarray, *, T_max: float = 3.0) -> dict:
    """The front Z/a(T) (increasing T) against Martin & Moyce's points with T ≤ ``T_max``
    (and within the run): Z linearly interpolated to each point's T, relative error
    (Z − Z_MM) / Z_MM. Returns ``rms_rel``, ``max_rel`` (of |error|) and ``n_points``."""
    T, Z = np.asarray(T, dtype=float), np.asarray(Z, dtype=float)
    Tr, Zr = martin_moyce()
    sel = (Tr <= T_max) & (Tr <= T.max())
    rel = (np.interp(Tr[sel], T, Z) - Zr[sel]) / Zr[sel]
    return {"rms_rel": float(np.sqrt(np.mean(rel ** 2))) if sel.any() else float("nan"),
            "max_rel": float(np.abs(rel).max()) if sel.any() else float("nan"),
            "n_points": int(sel.sum())}


def write_validation(out_dir, *, stream=None, T_max: float = 3.0) -> dict:
    """Front Z/a(T) of every frame of ``out_dir`` against Martin & Moyce: writes
    ``front.csv`` and ``dam_break_front.png``; prints RMS and max relative error for T ≤ 3."""
    import sys
    from pathlib import Path

    from ..io import open_result
    stream = stream or sys.stdout
    out = Path(out_dir)
    res = open_result(out)
    cfg = res.attrs["config"]
    a, g = float(cfg["a"]), float(cfg["g"])
    dx = float(res.attrs["dx"])
    T, Z = [], []
    for i in range(res.n_frames):
        f = res.frame(i)
        fl = f["kind"] == Kind.FLUID
        T.append(f["time"] * math.sqrt(2 * g / a))
        Z.append(front(f["position"][fl], dx) / a)
    T, Z = np.array(T), np.array(Z)
    Tr, Zr = martin_moyce()
    out_stats = front_error(T, Z, T_max=T_max)
    with open(out / "front.csv", "w") as fcsv:
        fcsv.write("# dam break surge front, Z = largest x of the connected fluid; "
                   "T = t sqrt(2g/a)\nT,Z_over_a\n")
        for t_, z_ in zip(T, Z):
            fcsv.write(f"{t_:.5f},{z_:.5f}\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(T, Z, "-", label=f"sphsim ({cfg.get('wall')} walls, nx = {cfg.get('nx')})")
    ax.plot(Tr, Zr, "o", mfc="none", label="Martin & Moyce (1952), a = 2.25 in")
    ax.set(xlabel="T = t √(2g/a)", ylabel="Z / a", title="dam break: surge front",
           xlim=(0, max(T.max(), 1)), ylim=(1, None))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "dam_break_front.png", dpi=110)
    plt.close(fig)
    head = f"dam break ({cfg.get('wall')} walls, nx = {cfg.get('nx')}): front vs Martin & Moyce"
    if out_stats["n_points"] == 0:
        print(f"{head}: the run ends at T = {T.max():.3g}, before Martin & Moyce's first point "
              f"(T = {Tr.min():.3g}): no error to report (run to t_end ≥ "
              f"{T_max / math.sqrt(2 * g / a):.3g} s for T ≤ {T_max:g})", file=stream)
        return out_stats
    print(f"{head} for T ≤ {T_max:g} ({out_stats['n_points']} points): RMS relative error "
          f"{out_stats['rms_rel']:.2%}, max {out_stats['max_rel']:.2%}", file=stream)
    return out_stats


def validate(result_dir, *, stream=None) -> list[dict]:
    """The surge front against Martin & Moyce (1952) for T ≤ 3 (:func:`write_validation`)."""
    import io
    from pathlib import Path

    from ..io import open_result
    st = write_validation(result_dir, stream=stream or io.StringIO())
    res = open_result(result_dir)
    cfg = res.attrs["config"]
    where = " (3D)" if res.attrs["dim"] == 3 else ""
    return [{"validation": f"dam break{where}, {cfg['wall']} walls, vs Martin & Moyce (1952)",
             "metric": "surge front Z/a, RMS (max) relative error for T ≤ 3",
             "value": f"{st['rms_rel']:.3f} ({st['max_rel']:.3f})", "target": "≤ 0.05",
             "pass": bool(st["rms_rel"] <= 0.05),
             "resolution": f"nx = {cfg['nx']} across a, δ-SPH {cfg['density_diffusion']}"
                           + (f", depth {cfg['depth']:g} a, z sides {cfg['z_sides']}"
                              if where else ""),
             "figure": str(Path(Path(result_dir).name) / "dam_break_front.png")}]


VALIDATIONS = {
    "dam_break_adami": {"nx": 40, "wall": "adami", "t_end": 0.2},
    "dam_break_lj": {"nx": 40, "wall": "lj", "t_end": 0.2},
    "dam_break_adami_no_diffusion": {"nx": 40, "wall": "adami", "t_end": 0.2,
                                     "density_diffusion": "none"},
}
VALIDATION_RUN = {"on_blowup": "warn"}
