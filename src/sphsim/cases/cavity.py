"""cavity: the lid-driven cavity, the flagship (the method's §5 example).

Unit square of fluid, L = U = ρ0 = 1, ν = 1/Re, c0 = 10 U (auto; more at Re = 100 from
nx ≈ 84 on, where the lid corner's pressure needs it: :func:`corner_sound_speed`), Tait
ξ = 1. Walls on all four sides; the top wall (y > 1, its corner blocks included) is the
lid, a solid sliding along itself at U in +x (:mod:`sphsim.motion`, ``displace=False``):
the wall velocity then depends on y only, is divergence-free, and puts no mass source into
the density rate at the top corners. The run stops at ``t_end`` or when steady
(:class:`SteadyKE`).

The scheme (each choice measured; the figures are in ``docs/cavity_validation.md``):
h = 2 dx; Adami walls (extrapolated wall pressure, ghost velocity) with the Lennard-Jones
repulsion of §2 as a backstop (``wall_backstop``: range r0 = ¾ of the wall spacing, so it
reaches only a quarter spacing into the fluid, halfway from the wall line to where the
first fluid row starts, and the model's default strength ½ (c0 r0 / h)²; at the stagnation
corner under the lid's downstream end the extrapolated pressure alone lets the fluid past
the wall line at h = 2 dx, by up to 0.16 dx at nx = 50 and 0.21 dx at Re = 1000);
particle shifting as a transport
velocity with A = 1 (:mod:`sphsim.shifting`: the shift's diffusivity A h |u|max is that of
advection at the kernel scale) and the density following the shifted motion; the
transport-velocity stress of Adami, Hu & Adams (2013); the central 2(d+2) viscous force of
§5 with its isotropic lattice factor; no density diffusion.

References: the converged incompressible solution (:func:`converged`: second-order finite
differences, Richardson-extrapolated, ``validation/reference/cavity_fd.py``), and Ghia, Ghia
& Shin (1982) as the literature column (:func:`ghia`; their table is itself 0.0025 / 0.0051 U
RMS from the converged solution at Re = 100, and at Re = 400 their v at x = 0.9063 is a
misprint).

The measurement (:func:`write_validation`): u on x = 0.5 and v on y = 0.5 by J^γ (Shepard)
interpolation, at the reference's points, for every frame of the last ``average_window``
(1 s) of simulated time, averaged with equal weights; RMS and max error in units of U over
the interior points. Over the fluid and walls (the walls at their own velocity, as PySPH's
post-processing does) and over the fluid alone: near the lid the fluid-only J^γ is
one-sided. Frames every 0.1 s: half the period 2L/c0 of the box's slowest acoustic mode, so
its wobble averages out over the window.
"""
from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np

from ..config import Param
from ..eos import Tait
from ..model import WCSPH
from ..motion import Constant, SolidMotion
from ..simulation import EveryTime, kinetic_energy
from ..state import Kind, ParticleState
from ..walls import box_wall_geometry, box_walls, get_model, layers_for
from . import (Setup, auto, check_kernel_range, choose_time_step, common_params, lattice,
               run_options, support_radius)
from .cavity_reference import _against, converged, ghia

NAME = "cavity"
DESCRIPTION = "lid-driven cavity, unit square, lid at y = 1 (Ghia, Ghia & Shin 1982)"
PARAMS = common_params(nx=50, t_end=10.0, h_over_dx=2.0, output_interval=0.1,
                       wall="adami", tait_xi=1.0, tait_C=-1.0,
                       c0_doc="10 U, U = 1 the lid speed, or more where the lid "
                              "corner's pressure needs it (corner_sound_speed)") + [
    Param("re", 100.0, "float", "", "Reynolds number U L / ν", lo=0, lo_open=True),
    Param("shifting", 1.0, "float", "", "particle-shifting coefficient A (0 = off)", lo=0,
          hi=10),
    Param("transport_stress", True, "bool", "",
          "transport-velocity stress (1/ρ)∇·(ρ u ⊗ δu) of the shift (Adami et al. 2013)"),
    Param("viscous", "central", "str", "", "dissipative force: central 2(d+2) (§5) or morris",
          choices=("central", "morris")),
    Param("density_filter", 0, "int", "", "Shepard density filter every n steps (0 = off)",
          lo=0, hi=100000),
    Param("density_diffusion", "none", "str", "",
          "δ-SPH density diffusion: none or molteni (Molteni & Colagrossi 2009)",
          choices=("none", "molteni")),
    Param("delta", 0.1, "float", "", "δ of the density diffusion", lo=0, hi=1),
    Param("wall_backstop", True, "bool", "",
          "with Adami walls, the Lennard-Jones repulsion too (lj_r0 auto: ¾ wall spacing, "
          "lj_D auto: ½(c0 r0/h)²): holds the fluid inside the walls at the lid's corners"),
    Param("steady_tol", 1e-4, "float", "", "steady when |ΔKE|/KE over the window is below",
          lo=0),
    Param("steady_window", 1.0, "float", "s", "window of simulated time for the steady test",
          lo=0, lo_open=True),
    Param("average_window", 1.0, "float", "s",
          "validation: centrelines averaged over the frames of the last window of time",
          lo=0),
    Param("average_interval", 0.01, "float", "s",
          "validation: frames every this much simulated time within the last "
          "average_window, beside output_interval (0: none; see window_frames)", lo=0),
]


class SteadyKE:
    """Stop criterion: max |KE(t') − KE(t)| / KE(t) < tol over every check t' in the last
    ``window``. Every check, not only the one a window back: a kinetic energy that still
    drifts under its acoustic wobble can come back to its value of one window ago by chance
    (Re = 1000, nx = 50: |ΔKE|/KE = 2e-7 at t = 26.6 against its neighbour a second back,
    while KE still rose by 0.3 % a second and the centreline error fell from 0.07 to 0.05
    between t = 21 and 26)."""

    def __init__(self, window: float, tol: float):
        self.window = window
        self.tol = tol
        self.history: list[tuple[float, float]] = []

    def __call__(self, sim):
        t = sim.state.time
        ke = kinetic_energy(sim.state)
        self.history.append((t, ke))
        if ke <= 0 or self.history[0][0] > t - self.window + 1e-9:
            return None  # the history does not span a whole window yet
        recent = [k for (tt, k) in self.history if tt >= t - self.window - 1e-9]
        change = max(abs(k - ke) for k in recent) / ke
        if change < self.tol:
            return (f"steady: kinetic energy within {change:.2e} (< {self.tol:g}) of its "
                    f"present value over the last {self.window:g} s")
        return None


def build(cfg: dict) -> Setup:
    return box_setup(cfg, 2, reference=lambda: ghia(cfg["re"]))


def box_setup(cfg: dict, dim: int, *, reference=None, leak_check: bool = False) -> Setup:
    """The lid-driven cavity in the unit square (dim = 2) or cube (dim = 3): fluid lattice,
    walls on every side, the top wall (y > 1, its corner blocks included) moving at U in +x.
    ``leak_check``: give the fluid's domain (half a wall spacing beyond the box) to the
    health check."""
    check_kernel_range(cfg, dim)
    dx = 1.0 / cfg["nx"]
    h = cfg["h_over_dx"] * dx
    nu = 1.0 / cfg["re"]
    U = 1.0
    derived = {"dx": dx, "h": h, "nu": nu}
    c0_corner = corner_sound_speed(nu, U, dx)
    c0 = auto(cfg, derived, "c0", max(10.0 * U, c0_corner),
              "10 U, U = 1 the lid speed (Mach 0.1)" if c0_corner <= 10.0 * U else
              f"√(3.59 ν U / (ε dx)) = {c0_corner:.4g}, above 10 U: the lid corner's "
              f"pressure at the nearest particle within ε = {CORNER_DENSITY:g} of ρ0 c0²")
    eos = Tait(rho0=1.0, c0=c0, xi=cfg["tait_xi"], C=cfg["tait_C"])
    wall = get_model(cfg["wall"])
    fluid = ParticleState.block(lattice([0] * dim, [1] * dim, dx), m=dx ** dim, rho=1.0)
    fluid.p[:] = eos.background
    dxw = wall.wall_spacing * dx
    walls = box_walls([0] * dim, [1] * dim, dxw,
                      layers_for(support_radius(cfg, h, dim), dxw),
                      sides=[(True, True)] * dim, rho0=1.0)
    walls.u[walls.x[:, 1] > 1.0, 0] = U
    walls.p[:] = eos.background
    state = ParticleState.concat(fluid, walls)
    # the lid slides along itself at U: a surface velocity, no displacement
    lid = np.nonzero((state.kind != Kind.FLUID) & (state.x[:, 1] > 1.0))[0]
    lid_motion = SolidMotion(lid, Constant(velocity=[U] + [0.0] * (dim - 1)),
                             displace=False, name="lid")
    if wall.mirror:
        state.extra["wall_normal"], state.extra["wall_depth"] = box_wall_geometry(
            state.x, state.kind, [0.0] * dim, [1.0] * dim)
    model, dt, limit, lims, crit = scheme(cfg, dim=dim, h=h, dx=dx, eos=eos, nu=nu, wall=wall,
                                          U=U)
    domain = (np.full(dim, -0.5 * dxw), np.full(dim, 1 + 0.5 * dxw)) if leak_check else None
    derived["dt_limits"] = lims
    return Setup(state=state, model=model, dt=dt, dt_limit=limit, t_end=cfg["t_end"],
                 derived=derived, reference=reference, domain=domain,
                 stop_criteria=[(crit, EveryTime(cfg["steady_window"] / 10))],
                 motions=[lid_motion], final_output=final_output(cfg), **run_options(cfg))


# the lid corner's largest density deviation that the sound speed allows (see
# corner_sound_speed): a third of the health check's 10 % bound, so that the corner's
# particles, whose density swings about this mean by up to half as much again, stay well
# inside it
CORNER_DENSITY = 0.03


def corner_sound_speed(nu: float, U: float, dx: float) -> float:
    """The sound speed at which the pressure of the lid's downstream corner stays within
    :data:`CORNER_DENSITY` of ρ0 c0² at the fluid particle nearest the corner.

    Where the moving lid meets a fixed wall, the Stokes flow of a 90° corner (Taylor's
    scraper) has the pressure p = 2 μ U (C sin θ + D cos θ) / r, D = 1/(π²/4 − 1),
    C = (π/2) D: at most 2.54 μ U / r, unbounded at the corner. The nearest particle of
    the lattice sits at r = dx/√2, where p = 3.59 μ U / dx, and a weakly compressible fluid
    carries it as a density deviation p / (ρ0 c0²) (Tait, ξ = 1): with c0 = 10 U, 7 % at
    Re = 100 and nx = 200, where a particle caught in the corner then reaches the 10 %
    health bound. Keeping it within ε takes c0² ≥ 3.59 ν U / (ε dx) (Morris et al. 1997's
    viscous bound on c0, with the corner's length scale, the spacing); the case takes the
    larger of this and 10 U."""
    return math.sqrt(3.59 * nu * U / (CORNER_DENSITY * dx))


def final_output(cfg: dict) -> tuple[float, float] | None:
    """(window, interval) of the frames the validation averages over: every
    ``average_interval`` in the last ``average_window``. The acoustic oscillation the
    weakly compressible cavity keeps has periods from about 2L/c0 = 0.2 s (c0 = 10 U) down;
    frames 0.1 s apart alias it into the mean (the Re = 100 score at nx = 50 moves by up to
    30 % of itself with the frames' phase), frames 0.01 s apart resolve it (every
    0.02 s gives the same score to 1 %)."""
    every = float(cfg.get("average_interval") or 0.0)
    window = float(cfg.get("average_window", 1.0))
    if every <= 0 or window <= 0 or every >= float(cfg.get("output_interval") or math.inf):
        return None
    return window, every


def centrelines(frames: list[dict], *, h: float, kernel: str, re: float, n_line: int = 101,
                walls: bool = False):
    """Centreline profiles from result frames, by Shepard-normalised interpolation J^γ
    (:func:`sphsim.operators.interpolate`) over the fluid particles of each frame, averaged
    over the given frames. Returns a dict with the fine lines and the values at Ghia's
    points, plus the errors in units of U.

    ``walls``: interpolate over fluid and wall particles, the walls carrying their own
    velocity (0, or U on the lid) with their stored volume m/ρ — the estimator of PySPH's
    cavity post-processing (Shepard over all arrays). Near a no-slip wall the fluid-only J^γ
    is one-sided and reads low where u climbs to the lid's U; with the walls it is not."""
    from ..operators import interpolate
    (yg, ug), (xg, vg) = ghia(re)
    line = np.linspace(0.0, 1.0, n_line)
    acc = None
    for f in frames:
        fl = np.ones(len(f["kind"]), bool) if walls else f["kind"] == Kind.FLUID
        x, m, rho, u = f["position"][fl], f["mass"][fl], f["density"][fl], f["velocity"][fl]
        pts_u = np.stack([np.full_like(line, 0.5), line], 1)
        pts_v = np.stack([line, np.full_like(line, 0.5)], 1)
        gu = np.stack([np.full_like(yg, 0.5), yg], 1)
        gv = np.stack([xg, np.full_like(xg, 0.5)], 1)
        vals = [interpolate(p, x, m, rho, u[:, c], h, kernel)
                for p, c in ((pts_u, 0), (pts_v, 1), (gu, 0), (gv, 1))]
        acc = vals if acc is None else [a + v for a, v in zip(acc, vals)]
    u_line, v_line, u_g, v_g = [a / len(frames) for a in acc]
    # the walls' own values (u = 0 or U at y = 0, 1; v = 0 at x = 0, 1) are boundary
    # conditions, not results: errors are taken over Ghia's interior points
    iu = (yg > 0) & (yg < 1)
    iv = (xg > 0) & (xg < 1)
    eu = u_g[iu] - ug[iu]
    ev = v_g[iv] - vg[iv]
    conv = converged(re)
    vs_conv = {}
    if conv is not None:
        (yc, uc), (xc, vc) = conv
        for who, uu, vv in (("", u_g, v_g), ("ghia_", ug, vg)):     # the run's, Ghia's
            for comp, pts, vals, sc, vref in (("u", yg, uu, yc, uc), ("v", xg, vv, xc, vc)):
                vs_conv[f"{who}rms_{comp}"], vs_conv[f"{who}max_{comp}"] = _against(
                    pts, vals, sc, vref)
    return {
        "vs_converged": vs_conv or None, "converged": conv,
        "line": line, "u_line": u_line, "v_line": v_line,
        "ghia_y": yg, "ghia_u": ug, "ghia_x": xg, "ghia_v": vg, "u_at_ghia": u_g,
        "v_at_ghia": v_g,
        "rms_u": float(np.sqrt(np.mean(eu ** 2))), "rms_v": float(np.sqrt(np.mean(ev ** 2))),
        "max_u": float(np.abs(eu).max()), "max_v": float(np.abs(ev).max()),
    }


def primary_vortex(frame: dict, *, h: float, kernel: str, n: int = 41):
    """Centre of the primary vortex: the minimum of the stream function ψ (u = ∂ψ/∂y) on a
    grid, ψ integrated upward from the bottom wall from J^γ-interpolated u. Returns
    ((x, y), sense) with sense = −1 for a clockwise vortex (the lid's sense, lid in +x)."""
    from ..operators import interpolate
    fl = frame["kind"] == Kind.FLUID
    x, m, rho, u = (frame["position"][fl], frame["mass"][fl], frame["density"][fl],
                    frame["velocity"][fl])
    g = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(g, g, indexing="xy")
    pts = np.stack([X.ravel(), Y.ravel()], 1)
    U = interpolate(pts, x, m, rho, u[:, 0], h, kernel).reshape(n, n)
    psi = np.cumsum(U, axis=0) / n
    j, i = np.unravel_index(np.argmin(psi), psi.shape)
    return (float(g[i]), float(g[j])), (-1 if psi[j, i] < 0 else 1)


def scheme(cfg: dict, *, dim: int, h: float, dx: float, eos, nu: float, wall, U: float):
    """The cavity's model, time step (δt, its limit, all limits) and steady-state stop
    criterion from ``cfg`` — the same in 2D and 3D (:mod:`sphsim.cases.cavity3d`)."""
    lj_D, lj_r0 = cfg.get("lj_D"), cfg.get("lj_r0")
    if cfg["wall_backstop"] and not wall.uses_lj:
        # The first wall layer lies half a wall spacing beyond the wall line, the first
        # fluid row starts half a spacing inside it: a range of ¾ spacing reaches a quarter
        # spacing into the fluid, halfway to where the fluid starts, so the repulsion acts
        # only on a particle already on its way out. The strength is the one WCSPH gives
        # the seed's walls, the stiffest whose oscillation the acoustic step resolves.
        lj_r0 = 0.75 * wall.wall_spacing * dx if lj_r0 is None else lj_r0
        lj_D = 0.5 * (eos.c0 * lj_r0 / h) ** 2 if lj_D is None else lj_D
    model = WCSPH(dim=dim, h=h, dx=dx, eos=eos, nu=nu, k=cfg["k"], kernel=cfg["kernel"],
                  wall=wall, lj_D=lj_D, lj_r0=lj_r0,
                  viscosity_correction="isotropic" if cfg["viscosity_correction"] else None,
                  viscous=cfg["viscous"], transport_stress=cfg["transport_stress"],
                  density_diffusion=cfg["density_diffusion"], delta=cfg["delta"])
    dt, limit, lims = choose_time_step(cfg, h=h, c0=eos.c0, u_max=U, nu=nu, a_max=0.0,
                                       visc_scale=model.visc_scale, model=model)
    return model, dt, limit, lims, SteadyKE(cfg["steady_window"], cfg["steady_tol"])


def window_frames(res, window: float | None = None) -> list[int]:
    """Indices of the frames of result ``res`` in the last ``window`` of simulated time
    (default: the run's ``average_window``, 1 s), one per scheduled output time."""
    cfg = res.attrs["config"]
    if window is None:
        window = float(cfg.get("average_window", 1.0))
    t = np.asarray(res.times)
    # a frame is written at the first step past its scheduled time: allow part of the
    # frame interval (a tenth of output_interval, half the denser average_interval, which
    # is closer to a step) so that the frame scheduled at t_end − window belongs to it
    fine = final_output(cfg)
    slack = 0.5 * fine[1] if fine else 0.1 * float(cfg.get("output_interval", 0.5))
    # the end-of-run frame can follow the scheduled one by a step: one sample, not two
    return [i for i in range(res.n_frames) if t[i] >= t[-1] - window - slack
            and (i == res.n_frames - 1 or t[i + 1] - t[i] > slack)]


def write_validation(out_dir, *, re: float, window: float | None = None, stream=None) -> dict:
    """Centrelines of ``out_dir``'s frames against Ghia: the J^γ profiles of every frame in
    the last ``window`` of simulated time (default: the run's ``average_window``, 1 s),
    averaged with equal weights — a steady flow's profile estimated as the time mean, which
    removes part of the acoustic and particle noise of single frames. Writes
    ``centreline.csv`` and ``cavity_re<Re>.png`` beside ``result.h5``; returns the errors
    (J^γ over fluid and walls, see the module docstring; the fluid-only estimator's under
    ``"fluid_only"``)."""
    import sys

    from ..io import open_result
    stream = stream or sys.stdout
    out = Path(out_dir)
    res = open_result(out)
    a = res.attrs
    h = float(a["h"])
    kernel = a["config"].get("kernel", "wendland_c2")
    if window is None:
        window = float(a["config"].get("average_window", 1.0))
    frames = [res.frame(i) for i in window_frames(res, window)]
    k = len(frames)
    c = centrelines(frames, h=h, kernel=kernel, re=re, walls=True)
    cf = c["fluid_only"] = centrelines(frames, h=h, kernel=kernel, re=re)
    from .cavity_reference import fluid_score
    pr = c["primary"] = fluid_score(frames, re, float(a["dx"]))
    c["times"] = [float(fr["time"]) for fr in frames]
    times = ", ".join(f"{fr['time']:.3f}" for fr in frames)
    with open(out / "centreline.csv", "w") as f:
        f.write(f"# lid-driven cavity Re={re:g}: u(y) at x=0.5 and v(x) at y=0.5, J^gamma "
                f"interpolation over the fluid and the walls (at their velocity; the "
                f"fluid-only columns over the fluid alone), averaged over the last {k} "
                f"frames (t = {times})\n")
        f.write("s,u_at_x0.5_y=s,v_at_y0.5_x=s,u_fluid_only,v_fluid_only\n")
        for s_, uu, vv, uf, vf in zip(c["line"], c["u_line"], c["v_line"], cf["u_line"],
                                      cf["v_line"]):
            f.write(f"{s_:.5f},{uu:.6f},{vv:.6f},{uf:.6f},{vf:.6f}\n")
    png = out / f"cavity_re{int(re)}.png"
    from .cavity_plot import figure
    figure(c, frames[-1], h=h, kernel=kernel, re=re, path=png)
    print(f"cavity Re = {re:g}, nx = {a['config'].get('nx')}, mean of the {k} frames in the "
          f"last {window:g} s (t = {frames[0]['time']:.3f} … {frames[-1]['time']:.3f}):",
          file=stream)
    print(f"  primary score, fluid particles against the converged solution: u "
          f"{pr['rms_u']:.4f} (max {pr['max_u']:.4f}), v {pr['rms_v']:.4f} (max "
          f"{pr['max_v']:.4f}) U", file=stream)
    print("  J^γ over fluid + walls at their velocity (as PySPH's post-processing)",
          file=stream)
    print(f"  u(y) at x = 0.5: RMS error {c['rms_u']:.4f} U, max {c['max_u']:.4f} U "
          f"over {len(c['ghia_y']) - 2} Ghia points", file=stream)
    print(f"  v(x) at y = 0.5: RMS error {c['rms_v']:.4f} U, max {c['max_v']:.4f} U "
          f"over {len(c['ghia_x']) - 2} Ghia points", file=stream)
    print(f"  (J^γ over the fluid alone: u {cf['rms_u']:.4f}, v {cf['rms_v']:.4f}, max "
          f"{max(cf['max_u'], cf['max_v']):.4f})", file=stream)
    cv = c["vs_converged"]
    if cv:
        print(f"  against the converged solution at the same points (finite differences, "
              f"sphsim/data/cavity_fd_re{int(re)}.csv): u {cv['rms_u']:.4f} (max "
              f"{cv['max_u']:.4f}), v {cv['rms_v']:.4f} (max {cv['max_v']:.4f}); Ghia's own "
              f"table against it: u {cv['ghia_rms_u']:.4f}, v {cv['ghia_rms_v']:.4f}",
              file=stream)
    print(f"  wrote {out / 'centreline.csv'} and {png}", file=stream)
    return c


# Targets of the primary score (fluid particles alone, against the converged solution):
# the RMS over the bins, u and v each, in units of U
PRIMARY_TARGETS = {(100, 50): 0.003, (100, 100): 0.0015, (100, 200): 0.001,
                   (400, 100): 0.004, (1000, 100): 0.01, (1000, 200): 0.005}
# and for the seed's walls (``wall=lj``, §2), the project's bar for that model (no Ghia
# target: the J^γ score's targets above are the default model's)
LJ_PRIMARY_TARGETS = {(100, 50): 0.01}

# RMS targets (u, v) in units of U against Ghia et al. for the J^γ (fluid + walls) score:
# at nx = 50 within the spread of PySPH's own cavity (0.0075 / 0.0063), at nx = 100 below
# what the literature resolution reaches; Re = 1000 at nx = 50: PySPH's own figures
TARGETS = {(100, 50): (0.006, 0.006), (100, 100): (0.004, 0.004), (400, 100): (0.01, 0.01),
           (1000, 50): (0.055, 0.051), (1000, 100): (0.02, 0.02)}


def validate(result_dir, *, stream=None) -> list[dict]:
    """Centrelines of the last second against Ghia et al. and the converged solution
    (:func:`write_validation`); the row's target from :data:`TARGETS` where one is set."""
    import io

    from ..io import open_result
    res = open_result(result_dir)
    cfg = res.attrs["config"]
    re = float(cfg["re"])
    if int(re) not in (100, 400, 1000) or re != int(re):
        print(f"cavity: no reference at Re = {re:g} (Ghia et al. tabulate 100, 400, 1000)",
              file=stream or sys.stdout)
        return []
    c = write_validation(result_dir, re=re, stream=stream or io.StringIO())
    rows = [_primary_row(c["primary"], re, cfg, res, Path(result_dir))]
    targets = (None if cfg.get("wall") == "lj" else TARGETS.get((int(re), int(cfg["nx"]))))
    cv = c["vs_converged"]
    value = (f"{c['rms_u']:.4f} / {c['rms_v']:.4f} ({max(c['max_u'], c['max_v']):.3f}) "
             f"[{c['fluid_only']['rms_u']:.4f} / {c['fluid_only']['rms_v']:.4f}]")
    if cv:
        value += (f" {{{cv['rms_u']:.4f} / {cv['rms_v']:.4f}; Ghia {cv['ghia_rms_u']:.4f} / "
                  f"{cv['ghia_rms_v']:.4f}}}")
    lj = ", lj walls" if cfg.get("wall") == "lj" else ""
    return rows + [{"validation": f"lid-driven cavity Re = {re:g} vs Ghia et al. (1982){lj}",
             "reference": "published",
             "metric": "RMS error of u(x=0.5) / v(y=0.5), units of U (max); J^γ over fluid + "
                       "walls [fluid only] {against the converged finite-difference "
                       "solution, where packaged: sphsim; Ghia}",
             "value": value,
             "target": " / ".join(f"≤ {t:g}" for t in targets) if targets else "—",
             "pass": bool(targets is None or all(
                 e <= t for e, t in zip((c["rms_u"], c["rms_v"]), targets))),
             "resolution": f"nx = {cfg['nx']}, h = {cfg['h_over_dx']} dx, "
                           f"t = {res.times[-1]:.1f}",
             "figure": str(Path(Path(result_dir).name) / f"cavity_re{int(re)}.png")}]


def _primary_row(p: dict, re: float, cfg: dict, res, result_dir) -> dict:
    """The validation row of the primary score (:func:`cavity_reference.fluid_score`),
    with the observed order of convergence from the next coarser validation run of the
    same Re and walls where its rows are kept beside this one (:func:`_observed_order`)."""
    lj = cfg.get("wall") == "lj"
    t = (LJ_PRIMARY_TARGETS if lj else PRIMARY_TARGETS).get((int(re), int(cfg["nx"])))
    order = _observed_order(result_dir, re, cfg, p)
    return {"validation": f"lid-driven cavity Re = {re:g} vs the converged solution "
                          f"(fluid particles alone){', lj walls' if lj else ''}",
            "reference": "converged",
            "metric": "RMS (max) over dx-wide bins of the fluid particles' error within "
                      "0.75 dx of each centreline, frames of the last second, units of U: "
                      "u / v",
            "value": f"{p['rms_u']:.4f} / {p['rms_v']:.4f} "
                     f"({max(p['max_u'], p['max_v']):.4f}){order}",
            "rms_u": float(p["rms_u"]), "rms_v": float(p["rms_v"]),
            "target": "—" if t is None else f"≤ {t:g} each",
            "pass": bool(t is None or (p["rms_u"] <= t and p["rms_v"] <= t)),
            "resolution": f"nx = {cfg['nx']}, h = {cfg['h_over_dx']} dx, "
                          f"t = {res.times[-1]:.1f}, {p['n_frames']} frames"}


def _observed_order(result_dir, re: float, cfg: dict, p: dict) -> str:
    """``"; observed order pu / pv from nx = N"``, p = log(e_N / e_nx) / log(nx / N), from
    the kept rows (``rows.json``) of the next coarser validation run of this Re, wall
    model and end time beside ``result_dir``; empty where there is none."""
    from ..validation import stored_rows
    best = None
    for name, over in VALIDATIONS.items():
        if (over["re"] == re and over.get("wall", "adami") == cfg.get("wall", "adami")
                and over["t_end"] == cfg.get("t_end", over["t_end"])
                and over["nx"] < cfg["nx"] and (best is None or over["nx"] > best[1])):
            doc = stored_rows(Path(result_dir).parent / name)
            rows = [r for r in (doc or {}).get("rows", []) if "rms_u" in r]
            if rows:
                best = (rows[0], over["nx"])
    if best is None:
        return ""
    r, n = best
    pu, pv = (math.log(r[c] / p[c]) / math.log(cfg["nx"] / n) for c in ("rms_u", "rms_v"))
    return f"; observed order {pu:.2f} / {pv:.2f} from nx = {n}"


VALIDATIONS = {
    "cavity_re100": {"nx": 50, "re": 100.0, "t_end": 10.0},
    "cavity_re100_nx100": {"nx": 100, "re": 100.0, "t_end": 10.0},
    "cavity_re100_nx200": {"nx": 200, "re": 100.0, "t_end": 10.0},
    "cavity_re100_lj": {"nx": 50, "re": 100.0, "t_end": 10.0, "wall": "lj"},
    "cavity_re400": {"nx": 100, "re": 400.0, "t_end": 30.0},     # t = 20 is not steady
    "cavity_re1000": {"nx": 50, "re": 1000.0, "t_end": 30.0},
    # at nx = 50 the kinetic energy still rises 2 % from t = 30 to 35 and is flat from 35
    "cavity_re1000_t40": {"nx": 50, "re": 1000.0, "t_end": 40.0},
    "cavity_re1000_nx100": {"nx": 100, "re": 1000.0, "t_end": 40.0},
    "cavity_re1000_nx200": {"nx": 200, "re": 1000.0, "t_end": 40.0},
}
