"""elliptical_drop: a circular drop stretched into an ellipse by its inertia (Monaghan 1994).

A drop of radius R = 1 and density ρ0 = 1, no gravity, no walls, starts with the velocity
u = −A0 x, v = A0 y (A0 = 100) and the pressure of that flow. Exact (Monaghan 1994,
*J. Comput. Phys.* 110:399): the velocity stays linear, u = −A x, v = A y, and the drop an
ellipse of semi-axes a R (along x) and R/a (along y), with

    dA/dt = A² (a⁴ − 1)/(a⁴ + 1),   da/dt = −a A,   A(0) = A0, a(0) = 1,
    p = P (1 − x²/(a R)² − y² a²/R²),  P = ρ0 A² R² / (a² + a⁻²).

:func:`exact` integrates the ODE (RK4); at t = 0.0076, a = 0.51427 and 1/a = 1.94452.

Score (:func:`semi_axes`): for a uniform ellipse, ⟨x²⟩ = a²/4 about its centroid, so the
semi-axes are 2√⟨x²⟩ and 2√⟨y²⟩ with the particle volumes m/ρ as weights; the area is πab.

Set-up: particles on a cell-centred lattice of spacing dx = R/nx inside the circle, scaled
about the centre (by ≤ 0.3 %) so that the set has the disc's second moment ⟨r²⟩ = R²/2
exactly (the lattice points inside a circle miss it by up to 0.6 %, erratically in nx);
volumes (dx s)², densities those of the exact pressure through the Tait law (§5; ξ = 7,
C = −1: p = 0 at the free surface), so the drop starts in the exact state.

Defaults, each for a reason measured in docs/free-surface-validation.md: c0 = 28 A0 R
(Mach 0.05 at the tip's peak speed; the area then changes by the mean density's change by
0.024 %); h = 3 dx (the strain stretches the lattice to 1.94 dx along y, and the kernel
sums must resolve the stretched spacing); δ-SPH ``molteni`` (without it the particle
pressures are noise); the renormalised continuity equation, dρ/dt = −ρ⟨∇·u⟩
(:func:`~sphsim.renormalised.renormalised_density_rate`: the seed's D~ sees a density change
where the strain meets the truncated support of the surface, which the flow then corrects
by deforming the surface layer — with D~ the area comes out 1.07 % short at nx = 20, with
the renormalised rate 0.03 %); no viscosity (the exact velocity is linear, so a viscous force would act only
where the kernel is truncated); no shifting (at a free surface it moves particles out of
the fluid).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..config import Param
from ..eos import Tait
from ..model import CONTINUITY, DENSITY_DIFFUSION, WCSPH
from ..state import Kind, ParticleState
from . import Setup, auto, check_kernel_range, choose_time_step, common_params, run_options

NAME = "elliptical_drop"
DESCRIPTION = "a free circular drop stretched into an ellipse (Monaghan 1994, exact ODE)"
T_END = 0.0076
PARAMS = common_params(nx=40, t_end=T_END, h_over_dx=3.0, output_interval=T_END / 38,
                       wall=None, tait_xi=7.0, tait_C=-1.0,
                       c0_doc="28 A0 R: Mach 0.05 at the tip's peak speed 1.37 A0 R") + [
    Param("A0", 100.0, "float", "1/s", "initial strain rate (u = −A0 x, v = A0 y)", lo=0,
          lo_open=True),
    Param("rho0", 1.0, "float", "kg/m³", "reference density", lo=0, lo_open=True),
    Param("alpha", 0.0, "float", "", "artificial viscosity α (ν = α h c0 / 8; 0 = off)",
          lo=0, hi=1),
    Param("density_diffusion", "molteni", "str", "",
          "δ-SPH density diffusion: none, molteni or antuono (fourtakas is molteni "
          "without gravity)",
          choices=DENSITY_DIFFUSION),
    Param("delta", 0.1, "float", "", "δ of the density diffusion", lo=0, hi=1),
    Param("continuity", "renormalised", "str", "",
          "density rate: renormalised (−ρ⟨∇·u⟩, exact for a linear velocity at the free "
          "surface) or k_family (the seed's D~^k)", choices=CONTINUITY),
    Param("shifting", 0.0, "float", "", "particle-shifting coefficient A (0 = off)", lo=0,
          hi=10),
]
VALIDATIONS = {"elliptical_drop_nx20": {"nx": 20}, "elliptical_drop": {"nx": 40},
               "elliptical_drop_nx80": {"nx": 80}}
TARGETS = {"major": 0.003, "minor": 0.010, "area": 0.001}

_RK4_STEP = 1e-4   # A δt per RK4 step: its error ∝ (A δt)⁴, a converged to ~1e-16


def _rhs(A, a):
    a4 = a ** 4
    return A * A * (a4 - 1.0) / (a4 + 1.0), -a * A


def exact(t, *, A0: float = 100.0):
    """(A(t), a(t)) of Monaghan's ODE by RK4 from A(0) = A0, a(0) = 1; ``t`` a scalar or an
    array of times ≥ 0 (any order). Semi-axes: a R along x, R/a along y. A falls
    monotonically (a < 1), so a step of _RK4_STEP / A at an interval's start holds
    A δt ≤ _RK4_STEP over it; the steps number ln(1/a) / _RK4_STEP in all."""
    t = np.asarray(t, dtype=float)
    flat = t.ravel()
    A_out = np.empty(t.size)
    a_out = np.empty(t.size)
    A, a, now = float(A0), 1.0, 0.0
    for i in np.argsort(flat):
        ti = float(flat[i])
        n = int(math.ceil((ti - now) * A / _RK4_STEP - 1e-9))
        if n > 0:
            h = (ti - now) / n
            for _ in range(n):
                k1 = _rhs(A, a)
                k2 = _rhs(A + 0.5 * h * k1[0], a + 0.5 * h * k1[1])
                k3 = _rhs(A + 0.5 * h * k2[0], a + 0.5 * h * k2[1])
                k4 = _rhs(A + h * k3[0], a + h * k3[1])
                A += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                a += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            now = ti
        A_out[i], a_out[i] = A, a
    return A_out.reshape(t.shape), a_out.reshape(t.shape)


def exact_pressure(x: np.ndarray, A: float, a: float, *, rho0: float = 1.0,
                   R: float = 1.0) -> np.ndarray:
    """p = P (1 − x²/(aR)² − y² a²/R²), P = ρ0 A² R² / (a² + a⁻²) (zero outside)."""
    P = rho0 * A * A * R * R / (a * a + 1.0 / (a * a))
    s = 1.0 - (x[:, 0] / (a * R)) ** 2 - (x[:, 1] * a / R) ** 2
    return P * np.maximum(s, 0.0)


def semi_axes(x: np.ndarray, V: np.ndarray) -> tuple[float, float]:
    """Semi-axes (along x, along y) of the uniform ellipse with the particles' second
    moments about their centroid, weights V: 2√⟨x²⟩, 2√⟨y²⟩."""
    w = V / V.sum()
    c = w @ x
    d = x - c
    return 2.0 * math.sqrt(w @ d[:, 0] ** 2), 2.0 * math.sqrt(w @ d[:, 1] ** 2)


def disc(nx: int, R: float = 1.0) -> tuple[np.ndarray, float]:
    """(positions (N, 2), spacing) of the drop's particles: the cell-centred lattice of
    spacing R/nx inside the circle, scaled to ⟨r²⟩ = R²/2 (see the module docstring)."""
    dx = R / nx
    g = (np.arange(-nx - 1, nx + 1) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    x = x[np.einsum("ij,ij->i", x, x) <= R * R]
    s = R / math.sqrt(2.0 * np.mean(np.einsum("ij,ij->i", x, x)))
    return x * s, dx * s


def u_max(A0: float, t_end: float) -> float:
    """The largest fluid speed up to t_end: A/a at the tip of the long axis (R = 1)."""
    t = np.linspace(0.0, t_end, 65)
    A, a = exact(t, A0=A0)
    return float(max(A0, np.max(A / a)))


def build(cfg: dict) -> Setup:
    check_kernel_range(cfg, 2)
    rho0, A0 = cfg["rho0"], cfg["A0"]
    x, dx = disc(cfg["nx"])
    h = cfg["h_over_dx"] * dx
    derived = {"dx": dx, "h": h}
    c0 = auto(cfg, derived, "c0", 28.0 * A0,
              f"28 A0 R = {28.0 * A0:g} m/s: Mach 0.05 at the tip's peak speed 1.37 A0 R")
    eos = Tait(rho0=rho0, c0=c0, xi=cfg["tait_xi"], C=cfg["tait_C"])
    p = exact_pressure(x, A0, 1.0, rho0=rho0)
    rho = eos.density(p + eos.background)
    u = np.stack([-A0 * x[:, 0], A0 * x[:, 1]], axis=1)
    state = ParticleState(x=x, u=u, m=rho * dx * dx, rho=rho, p=eos.pressure(rho),
                          kind=Kind.FLUID)
    nu = cfg["alpha"] * h * eos.c0 / 8.0   # Monaghan's α as a viscosity: α h c / (2(d+2))
    model = WCSPH(dim=2, h=h, dx=dx, eos=eos, nu=nu, k=cfg["k"], kernel=cfg["kernel"],
                  wall="lj", viscosity_correction="isotropic" if cfg["viscosity_correction"]
                  else None, density_diffusion=cfg["density_diffusion"], delta=cfg["delta"],
                  continuity=cfg["continuity"])
    um = u_max(A0, cfg["t_end"])
    dt, limit, lims = choose_time_step(cfg, h=h, c0=eos.c0, u_max=um, nu=nu,
                                       a_max=2.0 * A0 * um, visc_scale=model.visc_scale)
    derived.update(u_max=um, mach=um / eos.c0, nu=nu, dt_limits=lims)
    return Setup(state=state, model=model, dt=dt, dt_limit=limit, t_end=cfg["t_end"],
                 derived=derived, reference=lambda t: exact(t, A0=A0), **run_options(cfg))


def history(result_dir) -> dict:
    """Semi-axes of every frame of a result against the exact ones: arrays ``t``, ``a``,
    ``b`` (measured), ``a_ex``, ``b_ex``."""
    from ..io import open_result
    res = open_result(result_dir)
    cfg = res.attrs["config"]
    t, a, b = [], [], []
    for i in range(res.n_frames):
        f = res.frame(i)
        fl = f["kind"] == Kind.FLUID
        ai, bi = semi_axes(f["position"][fl], f["mass"][fl] / f["density"][fl])
        t.append(f["time"])
        a.append(ai)
        b.append(bi)
    t = np.array(t)
    _, a_ex = exact(t, A0=float(cfg["A0"]))
    return {"t": t, "a": np.array(a), "b": np.array(b), "a_ex": a_ex, "b_ex": 1.0 / a_ex,
            "cfg": cfg, "last": f}


def _figure(out: Path, hist: dict) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    f, cfg = hist["last"], hist["cfg"]
    fl = f["kind"] == Kind.FLUID
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 5))
    x = f["position"][fl]
    ax0.scatter(x[:, 0], x[:, 1], s=1.0, c="tab:blue", lw=0)
    th = np.linspace(0, 2 * math.pi, 400)
    ae = hist["a_ex"][-1]
    ax0.plot(ae * np.cos(th), np.sin(th) / ae, "k-", lw=0.8, label="exact ellipse")
    ax0.set(aspect="equal", xlabel="x", ylabel="y", xlim=(-1.3, 1.3),
            title=f"t = {f['time']:.4g} s, nx = {cfg['nx']}")
    ax0.legend(loc="upper right", fontsize=8)
    t = hist["t"] * 1e3
    ax1.plot(t, hist["b"], "-", c="tab:blue", label="sphsim, along y (major)")
    ax1.plot(t, hist["a"], "-", c="tab:orange", label="sphsim, along x (minor)")
    ax1.plot(t, hist["b_ex"], "k--", lw=0.8, label="exact")
    ax1.plot(t, hist["a_ex"], "k--", lw=0.8)
    ax1.set(xlabel="t (ms)", ylabel="semi-axis", title="elliptical drop: semi-axes")
    ax1.legend()
    ax1.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "elliptical_drop.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def validate(result_dir, *, stream=None) -> list[dict]:
    """Semi-axes and area at the last frame against the exact solution; writes
    ``axes.csv`` and ``elliptical_drop.png`` into ``result_dir``; returns report rows."""
    stream = stream or sys.stdout
    out = Path(result_dir)
    hist = history(out)
    cfg = hist["cfg"]
    with open(out / "axes.csv", "w") as fcsv:
        fcsv.write("# elliptical drop semi-axes from second moments; exact from Monaghan's "
                   "ODE\nt,a,b,a_exact,b_exact\n")
        for row in zip(hist["t"], hist["a"], hist["b"], hist["a_ex"], hist["b_ex"]):
            fcsv.write(",".join(f"{v:.7g}" for v in row) + "\n")
    fig = _figure(out, hist)
    a, b, ae, be = (hist[k][-1] for k in ("a", "b", "a_ex", "b_ex"))
    err = {"major": b / be - 1.0, "minor": a / ae - 1.0, "area": a * b - 1.0}
    res = (f"nx = {cfg['nx']}, h = {cfg['h_over_dx']:g} dx, c0 = {cfg['c0']:g}, "
           f"δ-SPH {cfg['density_diffusion']}, α = {cfg['alpha']:g}, "
           f"t = {hist['t'][-1]:.4g}")
    what = {"major": f"semi-axis along y (major) / exact ({be:.5f}) − 1",
            "minor": f"semi-axis along x (minor) / exact ({ae:.5f}) − 1",
            "area": "π a b / π − 1"}
    rows = []
    for k in ("major", "minor", "area"):
        rows.append({"validation": "elliptical drop vs Monaghan (1994), exact",
                     "reference": "exact", "metric": what[k], "value": f"{err[k]:+.5f}",
                     "target": f"within ±{TARGETS[k]:g}",
                     "pass": bool(abs(err[k]) <= TARGETS[k]), "resolution": res,
                     "figure": str(fig.relative_to(out.parent))})
        print(f"elliptical drop ({res}): {what[k]} = {err[k]:+.3%} "
              f"(target ±{TARGETS[k]:.1%})", file=stream)
    return rows
