"""standing_wave: the first sloshing mode of a tank, against wave theory.

A tank of length L = 1 with walls on the sides and the bottom, water of depth d = 0.5
(ρ0 = 1000, g = 9.81 in −y), free top; Tait (§5) ξ = 7, C = −1 (p = 0 at the free surface).
The first mode, k = π/L, amplitude A = 0.01 (kA = 0.031):

    η = A cos(kx) cos(ωt),   ω0² = g k tanh(k d)   (T0 = 2π/ω0 = 1.1818 s for the defaults),

and the period of Tadjbakhsh & Keller's (1960) third-order theory, ω = ω0 [1 + (kA)² ω2]
(:func:`period`; 0.0096 % longer than T0 at this amplitude), the reference. At this
amplitude the surface moves by 0.8 particle spacings at the default nx = 40; a surface
that moves by less than about a spacing is not well resolved by the particles at
h = 1.5 dx, and the wave then runs fast by an error that grows as the amplitude falls
(docs/free-surface-validation.md).

Initial state: the linear-theory state at t = 0, the instant the surface is at its highest
at x = 0 and the fluid at rest — surface η = A cos(kx), velocity 0, pressure

    p = ρ0 g [(d − y) + A cos(kx) cosh(ky) / cosh(kd)]   (y from the bottom),

which vanishes on the displaced surface (to O(kA²)) and is the pressure whose gradient
gives the mode's first acceleration; the hydrostatic pressure of the displaced column
ρ0 g (d + η − y) would instead push the whole depth sideways at first and leave the
difference to relax by sound waves. Particles: the cell-centred lattice of spacing
dx = d/nx over [0, L] × [0, d] (the still water), each point X moved by the mode's
displacement at t = 0,

    ξ = A (−sin kX cosh kY, cos kX sinh kY) / sinh kd,

which carries the surface row onto η, keeps the walls' and the bottom's rows on them and
is divergence-free: every particle keeps the volume dx² it has in still water, as in the
flow, which carries the still lattice into this one and back. Densities by the inverse
Tait law of that pressure, masses ρ dx². (A lattice stretched column by column instead,
by (d + η)/d with volumes dx² (1 + η/d), starts the particles of the high columns larger
than those of the low ones, a lattice that no flow from still water reaches and that the
hydrostatic pressure acts on through the discrete operators: with it the wave runs fast,
by 0.5 % more at 20 particles per depth, docs/free-surface-validation.md.)

Sound speed c0 = 10 √(g d), ten times the long-wave speed: the compressible fluid's period
is then 0.04 % longer than the incompressible one, so the incompressible theory is the
reference to well under the 0.5 % target (docs/free-surface-validation.md).
Viscosity: water's, ν = 1e-6. δ-SPH ``fourtakas`` (δ = 0.1) and Adami et al.'s (2012)
walls, as in the hydrostatic tank.

Measurement (:func:`surface`, :func:`fit_period`): the particles at the top of each
lattice column at t = 0 mark the surface; the elevation at the left wall is the first
mode's, (2/N) Σ_i y_i cos(k X_i) over the N markers, X_i = (i + ½) L/N the still-water
position of the i-th from the left (the mean level and the higher modes drop out), every
output frame. The period is that of a least-squares fit of
c + e^(−γt)(B cos ωt + C sin ωt) over the run, cross-checked by the mean spacing of the
zero crossings of η − c; the decay is e^(−γ 5T), the amplitude after five periods
relative to the first. The height of the single marker at the wall is fitted too: it is
the surface at the contact line, where the wall's extrapolated pressure acts, and
its period differs. What limits the accuracy: docs/free-surface-validation.md.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..config import ConfigError, Param
from ..eos import Tait
from ..model import CONTINUITY, DENSITY_DIFFUSION, WCSPH
from ..state import Kind, ParticleState
from ..walls import box_walls, get_model, layers_for
from . import (Setup, auto, check_kernel_range, choose_time_step, common_params, lattice,
               run_options, support_radius)

NAME = "standing_wave"
DESCRIPTION = "first sloshing mode of a tank, period vs wave theory"


def period(*, g: float = 9.81, L: float = 1.0, d: float = 0.5, A: float = 0.0) -> float:
    """T = 2π/ω of the first mode, k = π/L, of amplitude A: linear theory,
    ω0² = g k tanh(kd), with Tadjbakhsh & Keller's (1960) third-order correction
    ω = ω0 [1 + (kA)² (9σ⁻⁴ − 12σ⁻² − 3 − 2σ²)/64], σ = tanh kd (−1/8 in deep water,
    Rayleigh's; zero at kd = 1.058; −0.097 at kd = π/2). A = 0: linear theory."""
    k = math.pi / L
    s2 = math.tanh(k * d) ** 2
    w2 = (9.0 / s2 ** 2 - 12.0 / s2 - 3.0 - 2.0 * s2) / 64.0
    return 2.0 * math.pi / (math.sqrt(g * k * s2 ** 0.5) * (1.0 + (k * A) ** 2 * w2))


PARAMS = common_params(nx=40, t_end=None, h_over_dx=1.5, output_interval=None,
                       wall="adami", tait_xi=7.0, tait_C=-1.0, c0_doc="10 √(g d)") + [
    Param("L", 1.0, "float", "m", "tank length", lo=0, lo_open=True),
    Param("d", 0.5, "float", "m", "still-water depth (nx particles across it)", lo=0,
          lo_open=True),
    Param("A", 0.01, "float", "m", "initial amplitude at the walls", lo=0, lo_open=True),
    Param("g", 9.81, "float", "m/s²", "gravity (in −y)", lo=0, lo_open=True),
    Param("rho0", 1000.0, "float", "kg/m³", "reference density", lo=0, lo_open=True),
    Param("nu", 1e-6, "float", "m²/s", "kinematic viscosity (water)", lo=0),
    Param("density_diffusion", "fourtakas", "str", "",
          "δ-SPH density diffusion: none, molteni, fourtakas or antuono (see hydrostatic)",
          choices=DENSITY_DIFFUSION),
    Param("delta", 0.1, "float", "", "δ of the density diffusion", lo=0, hi=1),
    Param("continuity", "k_family", "str", "",
          "density rate: k_family (the seed's D~^k) or renormalised (−ρ⟨∇·u⟩)",
          choices=CONTINUITY),
]
VALIDATIONS = {"standing_wave": {"nx": 40}}
TARGET = 0.005   # period within 0.5 % of the third-order theory


def initial_pressure(x: np.ndarray, *, rho0, g, d, A, L) -> np.ndarray:
    """Linear theory at t = 0 (see the module docstring), y from the bottom."""
    k = math.pi / L
    y = x[:, 1]
    return rho0 * g * ((d - y) + A * np.cos(k * x[:, 0]) * np.cosh(k * y) / math.cosh(k * d))


def displacement(X: np.ndarray, *, d, A, L) -> np.ndarray:
    """Linear theory's particle displacement at t = 0 from the still-water position X
    (see the module docstring): ξ = A (−sin kX cosh kY, cos kX sinh kY) / sinh kd."""
    k = math.pi / L
    s = A / math.sinh(k * d)
    kx, ky = k * X[:, 0], k * X[:, 1]
    return np.stack([-s * np.sin(kx) * np.cosh(ky), s * np.cos(kx) * np.sinh(ky)], axis=1)


def build(cfg: dict) -> Setup:
    check_kernel_range(cfg, 2)
    L, d, A, g, rho0 = cfg["L"], cfg["d"], cfg["A"], cfg["g"], cfg["rho0"]
    if not A < 0.5 * d:
        raise ConfigError(f"amplitude A = {A:g} m must be below half the depth d = {d:g} m "
                          "(a small-amplitude wave; the lattice moves by up to A coth kd)")
    dx = d / cfg["nx"]
    h = cfg["h_over_dx"] * dx
    derived = {"dx": dx, "h": h}
    T = period(g=g, L=L, d=d, A=A)
    c0 = auto(cfg, derived, "c0", 10 * math.sqrt(g * d),
              f"10 √(g d) = 10 × {math.sqrt(g * d):.4g} m/s, ten times the long-wave speed")
    t_end = auto(cfg, derived, "t_end", 5 * T, f"five periods of the theory, T = {T:.5g} s")
    out_every = auto(cfg, derived, "output_interval", T / 60, "T / 60")
    eos = Tait(rho0=rho0, c0=c0, xi=cfg["tait_xi"], C=cfg["tait_C"])
    wall = get_model(cfg["wall"])
    x = lattice([0.0, 0.0], [L, d], dx)
    x += displacement(x, d=d, A=A, L=L)
    rho = eos.density(initial_pressure(x, rho0=rho0, g=g, d=d, A=A, L=L))
    fluid = ParticleState(x=x, u=0.0, m=rho * dx * dx, rho=rho, p=eos.pressure(rho),
                          kind=Kind.FLUID)
    dxw = wall.wall_spacing * dx
    radius = support_radius(cfg, h, 2)
    walls = box_walls([0.0, 0.0], [L, 1.2 * (d + A)], dxw, layers_for(radius, dxw),
                      sides=[(True, True), (True, False)], rho0=rho0)
    state = ParticleState.concat(fluid, walls)
    model = WCSPH(dim=2, h=h, dx=dx, eos=eos, nu=cfg["nu"], k=cfg["k"],
                  kernel=cfg["kernel"], wall=wall, body_acceleration=(0.0, -g),
                  lj_D=cfg.get("lj_D"), lj_r0=cfg.get("lj_r0"),
                  viscosity_correction="lattice" if cfg["viscosity_correction"] else None,
                  density_diffusion=cfg["density_diffusion"], delta=cfg["delta"],
                  continuity=cfg["continuity"])
    u_wave = A * (2 * math.pi / T) / math.tanh(math.pi * d / L)  # the surface's speed
    dt, limit, lims = choose_time_step(cfg, h=h, c0=eos.c0, u_max=u_wave, nu=cfg["nu"],
                                       a_max=g, visc_scale=model.visc_scale, model=model)
    derived.update(T_theory=T, T_linear=period(g=g, L=L, d=d), dt_limits=lims)
    opts = {**run_options(cfg), "output_interval": out_every}
    return Setup(state=state, model=model, dt=dt, dt_limit=limit, t_end=t_end,
                 derived=derived, **opts,
                 reference=lambda t: A * np.cos(2 * math.pi * np.asarray(t) / T),
                 domain=(np.array([-0.5 * dxw, -0.5 * dxw]),
                         np.array([L + 0.5 * dxw, np.nan])))


def top_particles(x: np.ndarray, rows: np.ndarray, dx: float) -> np.ndarray:
    """The rows among ``rows`` with no other of them above within half a spacing across
    (|Δx| < dx/2, Δy > dx/2): the top particle of each column of a lattice of spacing dx
    whose columns lean and whose rows tilt by much less than that; by x, left to right."""
    xs = x[rows]
    order = np.argsort(xs[:, 0], kind="stable")
    xo = xs[order]
    lo = np.searchsorted(xo[:, 0], xo[:, 0] - 0.5 * dx, side="right")
    hi = np.searchsorted(xo[:, 0], xo[:, 0] + 0.5 * dx, side="left")
    top = [i for i in range(len(xo))
           if not np.any(xo[lo[i]:hi[i], 1] > xo[i, 1] + 0.5 * dx)]
    return rows[order[top]]


def surface(result_dir) -> dict:
    """The free surface of every frame of a result, followed by its particles: the top
    particle of each lattice column at t = 0 is a marker (it stays on the surface). Returns
    arrays ``t``, ``wall`` (the height of the marker of the column next to x = 0),
    ``mode`` (the first mode's elevation at x = 0, (2/N) Σ_i y_i cos(k X_i) over the N
    markers, X_i = (i + ½) L/N the still-water position of the i-th from the left: the
    constant level drops out, Σ cos(k X_i) = 0, and so do the other modes cos(nkx), n ≠ 1),
    and ``cfg``."""
    from ..io import open_result
    res = open_result(result_dir)
    cfg = res.attrs["config"]
    dx = float(res.attrs["dx"])
    f0 = res.frame(0)
    markers = top_particles(f0["position"], np.nonzero(f0["kind"] == Kind.FLUID)[0], dx)
    X = (np.arange(len(markers)) + 0.5) * cfg["L"] / len(markers)
    wcos = 2.0 / len(markers) * np.cos(math.pi / cfg["L"] * X)
    t, wall, mode = [], [], []
    for i in range(res.n_frames):
        f = res.frame(i)
        y = f["position"][markers, 1]
        t.append(f["time"])
        wall.append(y[0])
        mode.append(wcos @ y)
    return {"t": np.array(t), "wall": np.array(wall), "mode": np.array(mode), "cfg": cfg}


def _lsq(t, y, w, gam):
    """Linear least squares of y on (1, e^(−γt) cos ωt, e^(−γt) sin ωt): (coefs, SSR)."""
    e = np.exp(-gam * t)
    M = np.stack([np.ones_like(t), e * np.cos(w * t), e * np.sin(w * t)], axis=1)
    c, *_ = np.linalg.lstsq(M, y, rcond=None)
    r = y - M @ c
    return c, float(r @ r)


def fit_period(t: np.ndarray, y: np.ndarray, T_guess: float) -> dict:
    """Least-squares fit of c + e^(−γt)(B cos ωt + C sin ωt): ``T`` = 2π/ω, ``gamma``,
    ``offset`` c, ``amplitude`` √(B² + C²), ``T_zero`` (from the zero crossings of y − c:
    twice their mean spacing) and ``n_zero`` (their number). ω and γ by a coarse grid,
    then successive refinement (the rest is linear)."""
    w0 = 2 * math.pi / T_guess
    wl, wh, gl, gh = 0.8 * w0, 1.2 * w0, -0.5 * w0 / (2 * math.pi), 0.5 * w0 / (2 * math.pi)
    best = None
    for _ in range(12):
        W = np.linspace(wl, wh, 41)
        G = np.linspace(gl, gh, 21)
        for w in W:
            for g in G:
                _, s = _lsq(t, y, w, g)
                if best is None or s < best[0]:
                    best = (s, w, g)
        dw, dg = (wh - wl) / 8, (gh - gl) / 8
        wl, wh, gl, gh = best[1] - dw, best[1] + dw, best[2] - dg, best[2] + dg
    _, w, gam = best
    c, _ = _lsq(t, y, w, gam)
    z = y - c[0]
    i = np.nonzero(np.sign(z[1:]) != np.sign(z[:-1]))[0]
    tz = t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])
    T_zero = 2 * (tz[-1] - tz[0]) / (len(tz) - 1) if len(tz) >= 2 else float("nan")
    return {"T": 2 * math.pi / w, "gamma": gam, "offset": c[0],
            "amplitude": math.hypot(c[1], c[2]), "T_zero": T_zero, "n_zero": len(tz)}


def _figure(out: Path, srf: dict, fit: dict, T: float) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cfg, t = srf["cfg"], srf["t"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, (srf["mode"] - fit["mode"]["offset"]) * 1e3, "-",
            label=f"sphsim, first mode at x = 0 (nx = {cfg['nx']} per depth)")
    ax.plot(t, (srf["wall"] - fit["wall"]["offset"]) * 1e3, "-", lw=0.8, alpha=0.7,
            label="sphsim, the surface particle at the wall")
    ax.plot(t, cfg["A"] * np.cos(2 * math.pi * t / T) * 1e3, "k--", lw=0.8,
            label=f"A cos(2πt/T), third-order theory T = {T:.4f} s")
    ax.set(xlabel="t (s)", ylabel="η at x = 0 (mm)",
           title=f"standing wave: surface at the wall (fitted T = {fit['mode']['T']:.4f} s)")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "standing_wave.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def validate(result_dir, *, stream=None) -> list[dict]:
    """Period and decay of the surface at the left wall against the third-order theory
    (:func:`period`, linear theory's beside it); writes
    ``surface.csv`` and ``standing_wave.png`` into ``result_dir``; returns report rows."""
    stream = stream or sys.stdout
    out = Path(result_dir)
    srf = surface(out)
    cfg, t = srf["cfg"], srf["t"]
    T = period(g=cfg["g"], L=cfg["L"], d=cfg["d"], A=cfg["A"])
    T0 = period(g=cfg["g"], L=cfg["L"], d=cfg["d"])
    fit = {k: fit_period(t, srf[k], T) for k in ("mode", "wall")}
    with open(out / "surface.csv", "w") as fcsv:
        fcsv.write("# standing wave at x = 0: first-mode elevation of the surface markers "
                   "and the height of the marker at the wall\nt,mode,wall\n")
        for row in zip(t, srf["mode"], srf["wall"]):
            fcsv.write(",".join(f"{v:.7g}" for v in row) + "\n")
    fig = str(_figure(out, srf, fit, T).relative_to(out.parent))
    f = fit["mode"]
    err = f["T"] / T - 1.0
    err_w = fit["wall"]["T"] / T - 1.0
    decay = math.exp(-f["gamma"] * 5 * T)
    res = (f"nx = {cfg['nx']} per depth, h = {cfg['h_over_dx']:g} dx, c0 = {cfg['c0']:g}, "
           f"{t[-1] / T:.1f} periods")
    rows = [{"validation": "standing wave (first mode) vs wave theory", "reference": "theory",
             "metric": f"period / {T:.4f} s − 1 (third order in kA; linear theory's "
                       f"{T0:.4f} s: {f['T'] / T0 - 1:+.4f}), first mode at x = 0, "
                       f"damped-cosine fit (its zero crossings: {f['T_zero'] / T - 1:+.4f}; "
                       f"the wall particle's fit: {err_w:+.4f})",
             "value": f"{err:+.4f}", "target": f"within ±{TARGET:g}",
             "pass": bool(abs(err) <= TARGET), "resolution": res, "figure": fig},
            {"validation": "standing wave (first mode): decay", "reference": "theory",
             "metric": "amplitude after 5 T / initial, e^(−5γT) of the fit (fitted "
                       f"amplitude {f['amplitude'] * 1e3:.3f} mm)",
             "value": f"{decay:.3f}", "target": "reported",
             "pass": bool(np.isfinite(decay)), "resolution": res, "figure": fig}]
    print(f"standing wave ({res}): period {f['T']:.5f} s vs {T:.5f} s ({err:+.3%}; linear "
          f"theory's {T0:.5f} s: {f['T'] / T0 - 1:+.3%}; zero crossings {f['T_zero']:.5f} s; "
          f"the wall particle {err_w:+.3%}), amplitude after 5 T {decay:.3f} of the first",
          file=stream)
    return rows
