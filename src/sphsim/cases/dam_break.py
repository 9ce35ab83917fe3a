"""dam_break: the collapse of a water column, against Martin & Moyce (1952).

A column of width a and height 2a (Martin & Moyce's n² = 2) at rest against the left wall of
a tank ``tank_width`` × a wide (default 6a: the front reaches Z ≈ 5.9a at T ≈ 4.4) and 3a
high, under gravity g; free surface (Tait ξ = 7, C = −1: p = 0 at the surface). Defaults
from Martin & Moyce's scales (auto): c0 = 10 √(2 g a) (about five times the largest speed
√(2 g · 2a) of a fall through the column: Mach ≈ 0.2), t_end at T = t √(2g/a) = 4.6, ten
frames per unit of T. The column starts at rest with the hydrostatic density. Walls: Adami's
(default) or the seed's Lennard-Jones walls (``wall=lj``).

The front is the largest x of the fluid connected to the column: particles are linked when
closer than 1.5 dx (so that a particle leaving the surface by more than half a spacing is a
droplet), and the component holding the particle nearest the left-bottom corner is the body
of water.

References (:func:`validate`): Martin & Moyce's Table 2 on their own clock — they could not
record the time origin and normalised every run to T = 1.19 at Z = 1.44 (their §4), so the
run's time is shifted the same way (:func:`on_their_clock`) and scored over the rows
1.43 ≤ T ≤ 3.33; the shift is reported and must converge with resolution. The raw clock
(their digitised figure, T ≤ 3) and the residual column height (Table 6) are reported
beside it.

Density diffusion: ``density_diffusion`` (default ``fourtakas``, Fourtakas et al. 2019: the
δ-SPH term with the hydrostatic density difference removed, so the column at rest is not
diffused out of equilibrium) and ``delta`` (0.1); it lowers the kernel-scale pressure noise
ten- to twentyfold, and without it the LJ-wall run blows up.

Adami walls carry a Lennard-Jones backstop (``wall_backstop``, default on; D = 5 g · 2a,
Monaghan's 1994 value for a free surface of depth 2a, r0 = the wall spacing): the
extrapolated wall pressure holds the fluid off a wall only where the fluid's own pressure
does, and at the free-surface contact line — the surge's tip, the column's edge against a 3D
tank's z walls — that pressure is about zero. It acts only on a fluid particle closer to the
wall than the fluid starts, along the wall's normal (``backstop = normal``,
:mod:`sphsim.backstop`): along each fluid–wall pair (``pair``) the wall lattice drags on the
particles that slide over it, which slows the surge (on Martin & Moyce's clock, nx = 40:
3.0 % RMS against 2.3 %).
"""
from __future__ import annotations

import csv
import math
from importlib import resources

import numpy as np

from ..config import ConfigError, Param
from ..eos import Tait
from ..model import BACKSTOPS, DENSITY_DIFFUSION, WCSPH
from ..monitors import MAX_DENSITY_DEVIATION
from ..state import Kind, ParticleState
from ..walls import box_wall_geometry, box_walls, get_model, layers_for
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
          "δ-SPH density diffusion: none, molteni (Molteni & Colagrossi 2009), fourtakas "
          "(Fourtakas et al. 2019, hydrostatic part removed) or antuono (Antuono et al. "
          "2010, the linear part of the density field removed)",
          choices=DENSITY_DIFFUSION),
    Param("delta", 0.1, "float", "", "δ of the density diffusion", lo=0, hi=1),
    Param("wall_backstop", True, "bool", "",
          "with Adami walls, the Lennard-Jones repulsion too (D = 5 g 2a, r0 = wall spacing)"),
    Param("backstop", "normal", "str", "",
          "how the Adami walls' backstop acts: normal (along the wall's normal, a function "
          "of the distance to the wall surface) or pair (along each fluid–wall pair, as the "
          "LJ walls' repulsion, §2)",
          choices=BACKSTOPS),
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
    # (the seed's LJ walls are that repulsion, along each pair: §2 as it stands)
    backstop = "pair" if wall.uses_lj else cfg["backstop"]
    if backstop == "normal":   # each wall particle's normal and depth (the tank's box)
        inner_lo = [0.0, 0.0] + ([] if dim == 2 else [-np.inf if box is not None else 0.0])
        inner_hi = [W, np.inf] + ([] if dim == 2 else [np.inf if box is not None else Dz])
        state.extra["wall_normal"], state.extra["wall_depth"] = box_wall_geometry(
            state.x, state.kind, inner_lo, inner_hi)
    u_ref = math.sqrt(2 * g * 2 * a)
    gvec = (0.0, -g, 0.0)[:dim]
    lj_D = cfg.get("lj_D")
    if lj_D is None and (wall.uses_lj or cfg["wall_backstop"]):
        lj_D = 5 * g * 2 * a  # Monaghan (1994): D ≈ 5 g H for a free surface of depth H
    try:
        model = WCSPH(dim=dim, h=h, dx=dx, eos=eos, nu=cfg["nu"], k=cfg["k"],
                      kernel=cfg["kernel"], wall=wall, body_acceleration=gvec, box=box,
                      lj_D=lj_D, lj_r0=cfg.get("lj_r0"), backstop=backstop,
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


def _table(name: str, cols: tuple[str, str]):
    text = resources.files("sphsim.data").joinpath(name).read_text()
    rows = list(csv.DictReader(l for l in text.splitlines() if not l.startswith("#")))
    return tuple(np.array([float(r[c]) for r in rows]) for c in cols)


def martin_moyce_table2():
    """(T, Z/a) of Martin & Moyce's Table 2 (n² = 2, a = 2.25 in), on their clock: every
    run normalised so that T = 1.19 at Z = 1.44 (their §4: the time origin was not
    recorded)."""
    return _table("dambreak_martin_moyce1952_table2_front_n2eq2.csv", ("T", "Z_over_a"))


def martin_moyce_table6():
    """(τ, H/(n² a)) of Martin & Moyce's Table 6: the residual column height against
    τ = t √(g/a), on the raw clock."""
    return _table("dambreak_martin_moyce1952_table6_height_n2eq2.csv", ("tau", "H_over_n2a"))


# Martin & Moyce's normalisation point (their §4) and the rows of Table 2 scored after it
T_NORM, Z_NORM = 1.19, 1.44
T_SCORED = (1.43, 3.33)


def on_their_clock(T: np.ndarray, Z: np.ndarray) -> dict:
    """The front on Martin & Moyce's clock: the run's time shifted so that its front
    reaches Z = 1.44 at T = 1.19 (their normalisation), then against Table 2's rows with
    1.43 ≤ T ≤ 3.33. Returns ``shift`` (added to the run's T), ``rms_rel``, ``max_rel`` and
    ``n_points`` (NaN where the run never reaches Z = 1.44 or the rows)."""
    T, Z = np.asarray(T, dtype=float), np.asarray(Z, dtype=float)
    nan = {"shift": math.nan, "rms_rel": math.nan, "max_rel": math.nan, "n_points": 0}
    reach = np.nonzero(Z >= Z_NORM)[0]
    if reach.size == 0 or reach[0] == 0:
        return nan
    i = int(reach[0])
    t_cross = T[i - 1] + (Z_NORM - Z[i - 1]) * (T[i] - T[i - 1]) / (Z[i] - Z[i - 1])
    shift = T_NORM - t_cross
    Tr, Zr = martin_moyce_table2()
    sel = (Tr >= T_SCORED[0]) & (Tr <= T_SCORED[1]) & (Tr <= T.max() + shift)
    if not sel.any():
        return {**nan, "shift": float(shift)}
    rel = (np.interp(Tr[sel], T + shift, Z) - Zr[sel]) / Zr[sel]
    return {"shift": float(shift), "rms_rel": float(np.sqrt(np.mean(rel ** 2))),
            "max_rel": float(np.abs(rel).max()), "n_points": int(sel.sum())}


def column_height_error(tau: np.ndarray, H: np.ndarray) -> dict:
    """The residual column height H/(n² a)(τ) against Table 6 on the raw clock: RMS and
    max relative error over the rows within the run."""
    tr, hr = martin_moyce_table6()
    sel = tr <= np.max(tau)
    if not sel.any():
        return {"rms_rel": math.nan, "max_rel": math.nan, "n_points": 0}
    rel = (np.interp(tr[sel], tau, H) - hr[sel]) / hr[sel]
    return {"rms_rel": float(np.sqrt(np.mean(rel ** 2))), "max_rel": float(np.abs(rel).max()),
            "n_points": int(sel.sum())}


def column_height(x: np.ndarray, dx: float) -> float:
    """Height of the water at the left wall: the top of the highest fluid particle within
    one spacing of it (its centre + dx/2)."""
    near = x[:, 0] < x[:, 0].min() + dx
    return float(x[near, 1].max() + 0.5 * dx) if near.any() else math.nan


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
    T, Z, H, dev = [], [], [], []
    rho0 = float(cfg.get("rho0", 1000.0))
    for i in range(res.n_frames):
        f = res.frame(i)
        fl = f["kind"] == Kind.FLUID
        T.append(f["time"] * math.sqrt(2 * g / a))
        Z.append(front(f["position"][fl], dx) / a)
        H.append(column_height(f["position"][fl], dx) / (2 * a))
        dev.append(float(np.max(np.abs(f["density"][fl] / rho0 - 1.0))) if fl.any() else 0.0)
    T, Z, H, dev = np.array(T), np.array(Z), np.array(H), np.array(dev)
    Tr, Zr = martin_moyce()
    out_stats = front_error(T, Z, T_max=T_max)
    out_stats["their_clock"] = on_their_clock(T, Z)
    out_stats["height"] = column_height_error(T / math.sqrt(2.0), H)   # τ = t √(g/a)
    # a run validated with on_blowup = "warn" goes on past the health check's bound: say
    # from when its state is one that check would have stopped (the front is then not
    # the fluid's any more, if it has come apart)
    bad = np.nonzero(~(dev <= MAX_DENSITY_DEVIATION))[0]
    out_stats["unhealthy"] = (None if bad.size == 0 else
                              {"t": float(res.frame(int(bad[0]))["time"]),
                               "max_dev": float(np.nanmax(dev)) if np.isfinite(dev).any()
                               else math.inf})
    with open(out / "front.csv", "w") as fcsv:
        fcsv.write("# dam break surge front, Z = largest x of the connected fluid; "
                   "T = t sqrt(2g/a); H = water height at the left wall / (2a)\n"
                   "T,Z_over_a,H_over_n2a\n")
        for t_, z_, h_ in zip(T, Z, H):
            fcsv.write(f"{t_:.5f},{z_:.5f},{h_:.5f}\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(T, Z, "-", label=f"sphsim ({cfg.get('wall')} walls, nx = {cfg.get('nx')})")
    ax.plot(Tr, Zr, "o", mfc="none", label="Martin & Moyce (1952), a = 2.25 in")
    tc = out_stats["their_clock"]
    if math.isfinite(tc["shift"]):
        T2, Z2 = martin_moyce_table2()
        ax.plot(T + tc["shift"], Z, "--", label=f"sphsim on their clock (T + {tc['shift']:.3f})")
        ax.plot(T2, Z2, "ks", mfc="none", ms=5, label="Martin & Moyce Table 2 (normalised)")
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
    tc = out_stats["their_clock"]
    print(f"{head}: on their clock (front at Z = {Z_NORM} at T = {T_NORM}, shift "
          f"{tc['shift']:+.3f}), Table 2 for {T_SCORED[0]} ≤ T ≤ {T_SCORED[1]} "
          f"({tc['n_points']} rows): RMS {tc['rms_rel']:.2%}, max {tc['max_rel']:.2%}; "
          f"raw clock for T ≤ {T_max:g} ({out_stats['n_points']} points): RMS "
          f"{out_stats['rms_rel']:.2%}, max {out_stats['max_rel']:.2%}; column height vs "
          f"Table 6 (raw clock): RMS {out_stats['height']['rms_rel']:.2%}", file=stream)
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
    tc, hh = st["their_clock"], st["height"]
    resolution = (f"nx = {cfg['nx']} across a, δ-SPH {cfg['density_diffusion']}"
                  + (f", depth {cfg['depth']:g} a, z sides {cfg['z_sides']}" if where else ""))
    rows = [{"validation": f"dam break{where}, {cfg['wall']} walls, vs Martin & Moyce (1952) "
                           "on their clock",
             "reference": "published",
             "metric": f"front Z/a vs Table 2, {T_SCORED[0]} ≤ T ≤ {T_SCORED[1]}, the run "
                       f"shifted to Z = {Z_NORM} at T = {T_NORM}: RMS (max) relative error "
                       "[shift; raw clock T ≤ 3: RMS (max); column height vs Table 6]",
             "value": (f"{tc['rms_rel']:.3f} ({tc['max_rel']:.3f}) [shift {tc['shift']:+.3f}; "
                       f"{st['rms_rel']:.3f} ({st['max_rel']:.3f}); {hh['rms_rel']:.3f}]"
                       if tc["rms_rel"] < 1.0 else "— (the fluid has come apart)")
                      + _unhealthy(st["unhealthy"]),
             "target": "≤ 0.03 (max ≤ 0.05)",
             "pass": bool(tc["rms_rel"] <= 0.03 and tc["max_rel"] <= 0.05
                          and st["unhealthy"] is None),
             "resolution": resolution,
             "figure": str(Path(Path(result_dir).name) / "dam_break_front.png")}]
    rows += _shift_convergence(Path(result_dir), cfg, tc["shift"])
    return rows


def _unhealthy(u) -> str:
    if u is None:
        return ""
    return (f"; from t = {u['t']:.3g} s the fluid's density deviates by more than "
            f"{MAX_DENSITY_DEVIATION:.0%} (up to {u['max_dev']:.0%}), where the health check "
            "stops a run by default")


def _shift_convergence(result_dir, cfg, shift) -> list[dict]:
    """The shift's change from the next coarser validation run of the same walls (a
    sibling result directory), where there is one: it must converge."""
    coarser = None
    for name, over in VALIDATIONS.items():
        sib = result_dir.parent / name
        if (over.get("wall") == cfg["wall"] and over.get("nx", 0) < cfg["nx"]
                and over.get("density_diffusion", "fourtakas") == cfg["density_diffusion"]
                and (sib / "front.csv").exists() and sib != result_dir):
            if coarser is None or over["nx"] > coarser[1]:
                coarser = (sib, over["nx"])
    if coarser is None:
        return []
    d = np.loadtxt(coarser[0] / "front.csv", delimiter=",", comments="#", skiprows=2)
    other = on_their_clock(d[:, 0], d[:, 1])["shift"]
    change = abs(shift - other)
    return [{"validation": f"dam break, {cfg['wall']} walls: the clock shift converges",
             "reference": "converged",
             "metric": "|shift(nx) − shift(coarser nx)|",
             "value": f"{change:.3f} ({other:+.3f} at nx = {coarser[1]}, {shift:+.3f} at "
                      f"nx = {cfg['nx']})",
             "target": "≤ 0.03", "pass": bool(change <= 0.03),
             "resolution": f"nx = {coarser[1]} → {cfg['nx']}"}]


VALIDATIONS = {
    "dam_break_adami": {"nx": 40, "wall": "adami", "t_end": 0.2},
    "dam_break_adami_nx80": {"nx": 80, "wall": "adami", "t_end": 0.2},
    "dam_break_lj": {"nx": 40, "wall": "lj", "t_end": 0.2},
    "dam_break_adami_no_diffusion": {"nx": 40, "wall": "adami", "t_end": 0.2,
                                     "density_diffusion": "none"},
}
VALIDATION_RUN = {"on_blowup": "warn"}
