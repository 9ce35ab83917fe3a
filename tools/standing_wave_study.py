"""Why the standing wave's period differs from linear theory: runs and measures variants.

Every run is the case ``standing_wave`` on one thread, one at a time, each in a fresh
process under ``nice``, with the variant's parameters (and, for some, a change to the
built set-up: :data:`VARIANTS`), into ``--work`` (default /tmp/standing_wave_study); a run
whose complete result is already there is measured again, not rerun (``--rerun`` to redo
them). Every result is measured these ways, each as a period error against linear theory
T0 = 2π/√(g k tanh kd) unless said otherwise:

- ``mode``: the case's own measure (sphsim.cases.standing_wave.surface / fit_period), the
  first mode's elevation at x = 0 from the surface markers, damped-cosine fit;
- ``mode_TK``: the same fit against Tadjbakhsh & Keller's third-order period at the
  fitted amplitude (sphsim.cases.standing_wave.period(A=...));
- ``mode_zc``: the zero crossings of that same signal; ``1st half``, ``2nd half``: the
  fit over each half of the run;
- ``gauge``: the sloshing tank's measure (examples/sloshing_tank.toml, the reference
  ``natural_frequency``): the up-crossings of the free-surface elevation on the vertical
  line x = 0.05 (the kernel sum of the fluid crossing ½, as sphsim's gauge probe),
  computed from the output frames.

``--sloshing DIR`` measures a stored sloshing-tank result the same ways over its free
oscillation (t ≥ 4.5 s), and its own gauge probe as its reference does.

    PYTHONPATH=src python tools/standing_wave_study.py [--nx 20] [--t-end 6]
        [--only NAME ...] [--sloshing RESULT_DIR]

The variants ``periodic*`` run the wave in a channel of length 2L, periodic in x, with
the bottom wall only (:func:`periodic_channel`): the same mode without side walls.

The table in docs/free-surface-validation.md: ``--t-end 6`` (five periods) at nx = 20 for
every variant, ``--nx 40 --t-end 6 --only base A_10``, and ``--sloshing`` on the stored
result of ``sphsim validate examples/sloshing_tank.toml``. Each nx = 20 run takes about a
minute on one core, each nx = 40 run about four.
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from sphsim.cases import lattice
from sphsim.cases import standing_wave as sw
from sphsim.io import open_result
from sphsim.operators import shepard
from sphsim.references import crossing_period
from sphsim.state import Kind
from sphsim.walls import AdamiWalls


def moving_start(cfg, setup):
    """The linear-theory state at t = T/4 instead of t = 0: the still-water lattice (surface
    flat, volumes dx²) in the hydrostatic pressure ρ0 g (d − y), moving with the mode's
    velocity u = (g A k/ω) sin kx cosh ky / cosh kd, v = −(g A k/ω) cos kx sinh ky / cosh kd
    (φ = −(g A/ω) cos kx cosh ky / cosh kd sin ωt at sin ωt = 1)."""
    st, model = setup.state, setup.model
    nf, L, d, A, g = st.n_fluid, cfg["L"], cfg["d"], cfg["A"], cfg["g"]
    dx = d / cfg["nx"]
    x = lattice([0.0, 0.0], [L, d], dx)
    assert x.shape[0] == nf
    k = math.pi / L
    w = 2 * math.pi / sw.period(g=g, L=L, d=d)
    a = g * A * k / w / math.cosh(k * d)
    rho = model.eos.density(cfg["rho0"] * g * (d - x[:, 1]))
    st.x[:nf] = x
    st.u[:nf, 0] = a * np.sin(k * x[:, 0]) * np.cosh(k * x[:, 1])
    st.u[:nf, 1] = -a * np.cos(k * x[:, 0]) * np.sinh(k * x[:, 1])
    st.rho[:nf] = rho
    st.m[:nf] = rho * dx * dx
    st.p[:nf] = model.eos.pressure(rho)


def stretched_start(cfg, setup):
    """The still lattice with each column stretched by (d + η)/d, η = A cos kx, at rest in
    the case's linear-theory pressure, volumes dx² (1 + η/d): particles larger in the high
    columns than in the low ones."""
    st, model = setup.state, setup.model
    nf, L, d, A = st.n_fluid, cfg["L"], cfg["d"], cfg["A"]
    dx = d / cfg["nx"]
    x = lattice([0.0, 0.0], [L, d], dx)
    stretch = 1.0 + A * np.cos(math.pi * x[:, 0] / L) / d
    x[:, 1] *= stretch
    rho = model.eos.density(sw.initial_pressure(x, rho0=cfg["rho0"], g=cfg["g"], d=d, A=A,
                                                L=L))
    st.x[:nf] = x
    st.u[:nf] = 0.0
    st.rho[:nf] = rho
    st.m[:nf] = rho * dx * dx * stretch
    st.p[:nf] = model.eos.pressure(rho)


class ClampedAdami(AdamiWalls):
    """Adami et al.'s walls with the extrapolated wall pressure bounded below by 0 (no
    suction from the dry wall above the water line), the wall density by the Tait law."""

    def update(self, model, state, u_visc):
        super().update(model, state, u_visc)
        nf = state.n_fluid
        neg = np.nonzero(state.p[nf:] < 0.0)[0] + nf
        state.p[neg] = 0.0
        state.rho[neg] = model.eos.density(np.zeros(neg.size))


def clamp_walls(cfg, setup):
    setup.model.wall = ClampedAdami()


def periodic_channel(cfg, setup):
    """The same wave in a channel of length 2L, periodic in x, with the bottom wall only:
    the mode cos kx (k = π/L) with no side walls. The lattice, its displacement, the
    pressure and the wall model are the case's, over [0, 2L)."""
    from sphsim.model import WCSPH
    from sphsim.state import ParticleState
    from sphsim.walls import box_walls, layers_for
    m = setup.model
    L, d, A, g, rho0 = cfg["L"], cfg["d"], cfg["A"], cfg["g"], cfg["rho0"]
    dx = d / cfg["nx"]
    x = lattice([0.0, 0.0], [2 * L, d], dx)
    x += sw.displacement(x, d=d, A=A, L=L)
    x[:, 0] %= 2 * L
    rho = m.eos.density(sw.initial_pressure(x, rho0=rho0, g=g, d=d, A=A, L=L))
    fluid = ParticleState(x=x, u=0.0, m=rho * dx * dx, rho=rho, p=m.eos.pressure(rho),
                          kind=Kind.FLUID)
    dxw = m.wall.wall_spacing * dx
    walls = box_walls([0.0, 0.0], [2 * L, 1.2 * (d + A)], dxw,
                      layers_for(m.kernel.radius(m.h), dxw),
                      sides=["periodic", (True, False)], rho0=rho0)
    setup.state = ParticleState.concat(fluid, walls)
    setup.model = WCSPH(dim=2, h=m.h, dx=dx, eos=m.eos, nu=cfg["nu"], k=cfg["k"],
                        kernel=cfg["kernel"], wall=cfg["wall"], body_acceleration=(0.0, -g),
                        box=[2 * L, 0.0], density_diffusion=cfg["density_diffusion"],
                        delta=cfg["delta"],
                        viscosity_correction="lattice" if cfg["viscosity_correction"] else None)
    setup.domain = None


def periodic_shifted(cfg, setup):
    """:func:`periodic_channel` with particle shifting, A = 1."""
    from sphsim.shifting import Shifting
    periodic_channel(cfg, setup)
    setup.shifting = Shifting(A=1.0)


# name: (--set overrides, hook(cfg, setup) applied to the built set-up or None, what)
A10 = {"A": 0.01}   # the variants about the small wave, A = 0.4 dx at nx = 20

VARIANTS = {
    "base": ({}, None, "the defaults (A = 0.0375): displaced lattice, volumes dx^2, at rest"),
    "A_10": (A10, None, "A = 0.01, displaced lattice, at rest"),
    "stretched": (A10, stretched_start, "A = 0.01, columns stretched, volumes dx^2 (1 + eta/d)"),
    "moving": (A10, moving_start, "A = 0.01, flat lattice, the mode's velocity (t = T/4)"),
    "c0_31": ({**A10, "c0": 31.3209}, None, "A = 0.01, c0 of the sloshing case file"),
    "clamp": (A10, clamp_walls, "A = 0.01, Adami wall pressure clamped at >= 0"),
    "no_delta": ({**A10, "density_diffusion": "none"}, None, "A = 0.01, no density diffusion"),
    "A_5": ({"A": 0.005}, None, "A = 0.005"),
    "A_20": ({"A": 0.02}, None, "A = 0.02"),
    "A_37": ({"A": 0.037}, None, "A = 0.037, the sloshing run's free wave"),
    "h2": ({**A10, "h_over_dx": 2.0}, None, "A = 0.01, h = 2 dx"),
    "h2_A_37": ({"h_over_dx": 2.0, "A": 0.037}, None, "A = 0.037, h = 2 dx"),
    "periodic": (A10, periodic_channel, "A = 0.01, periodic channel 2L, no side walls"),
    "periodic_c0_2x": ({**A10, "c0": 44.2944}, periodic_channel,
                       "A = 0.01, periodic channel, twice the sound speed"),
    "periodic_k0": ({**A10, "k": 0.0}, periodic_channel, "A = 0.01, periodic channel, k = 0"),
    "periodic_k2": ({**A10, "k": 2.0}, periodic_channel, "A = 0.01, periodic channel, k = 2"),
    "periodic_shift": (A10, periodic_shifted, "A = 0.01, periodic channel, shifting A = 1"),
    "periodic_A_5": ({"A": 0.005}, periodic_channel, "A = 0.005, periodic channel"),
}


def markers_mode(res, L: float, dx: float, span: float | None = None):
    """The first mode at x = 0 from the top particle of each column at frame 0, per frame:
    (t, mode, wall marker height), as sphsim.cases.standing_wave.surface (whose result
    needs the case's config; this one reads any 2D result of a tank [0, L], or of a
    channel [0, span) of whole wavelengths)."""
    f0 = res.frame(0)
    mk = sw.top_particles(f0["position"], np.nonzero(f0["kind"] == Kind.FLUID)[0], dx)
    X = (np.arange(len(mk)) + 0.5) * (span or L) / len(mk)
    wcos = 2.0 / len(mk) * np.cos(math.pi / L * X)
    t, mode, wall = [], [], []
    for i in range(res.n_frames):
        f = res.frame(i)
        y = f["position"][mk, 1]
        t.append(f["time"])
        mode.append(wcos @ y)
        wall.append(y[0])
    return np.array(t), np.array(mode), np.array(wall)


def gauge_series(res, xg: float, h: float, dx: float):
    """The elevation on the line x = xg per frame: the highest point where the fluid's kernel
    sum Σ V_b w is ½ (as sphsim.probes.GaugeProbe), every dx/4, linearly interpolated."""
    t, eta = [], []
    for i in range(res.n_frames):
        f = res.frame(i)
        fl = f["kind"] == Kind.FLUID
        x, m, rho = f["position"][fl], f["mass"][fl], f["density"][fl]
        near = np.abs(x[:, 0] - xg) < 2.5 * h
        x, m, rho = x[near], m[near], rho[near]
        s = np.arange(x[:, 1].min() - h, x[:, 1].max() + 2 * h, 0.25 * dx)
        pts = np.column_stack([np.full(s.size, xg), s])
        frac = shepard(np.concatenate([x, pts]), np.r_[m, np.zeros(s.size)],
                       np.r_[rho, np.ones(s.size)], h)[len(x):]
        j = int(np.nonzero(frac >= 0.5)[0][-1])
        f0, f1 = frac[j], frac[j + 1]
        t.append(f["time"])
        eta.append(s[j] + (f0 - 0.5) / (f0 - f1) * (s[j + 1] - s[j]))
    return np.array(t), np.array(eta)


def measure(path, *, L=1.0, d=0.5, g=9.81, after=0.0, xg=0.05) -> dict:
    """The period errors of one result (see the module docstring), from t ≥ ``after``."""
    res = open_result(path)
    dx, h = float(res.attrs["dx"]), float(res.attrs["h"])
    T = sw.period(g=g, L=L, d=d)
    f0 = res.frame(0)
    channel = float(f0["position"][f0["kind"] == Kind.FLUID, 0].max()) > 1.5 * L
    t, mode, wall = markers_mode(res, L, dx, 2 * L if channel else None)
    sel = t >= after
    ts, ms = t[sel] - t[sel][0], mode[sel]
    fit = sw.fit_period(ts, ms, T)
    half = ts <= 0.5 * ts[-1]
    first = sw.fit_period(ts[half], ms[half], T)
    last = sw.fit_period(ts[~half], ms[~half], T)
    if channel:    # (the gauge's kernel sum does not wrap around the periodic axis)
        Tg, tc = math.nan, []
    else:
        tg, eta = gauge_series(res, xg, h, dx)
        sg = tg >= after
        Tg, tc = crossing_period(tg[sg], eta[sg])
    T_nl = sw.period(g=g, L=L, d=d, A=fit["amplitude"])
    return {"mode": fit["T"] / T - 1, "mode_zc": fit["T_zero"] / T - 1,
            "mode_nl": fit["T"] / T_nl - 1,
            "first": first["T"] / T - 1, "last": last["T"] / T - 1,
            "gauge": Tg / T - 1, "gauge_n": max(len(tc) - 1, 0),
            "amp_mm": fit["amplitude"] * 1e3, "decay_per_T": math.exp(-fit["gamma"] * T),
            "t_end": float(t[-1])}


def _run_one(name: str, nx: int, t_end: float, out: str) -> None:
    """One variant, in this process (the study runs each in a fresh one)."""
    from sphsim.runner import run_case
    sets, hook, _ = VARIANTS[name]
    if hook is not None:
        build = sw.build

        def patched(cfg):
            setup = build(cfg)
            hook(cfg, setup)
            return setup
        sw.build = patched
    run_case("standing_wave", out, overrides={"nx": nx, **sets}, t_end=t_end,
             overwrite=True, threads=1, progress=False)


def run_variant(name, *, nx, t_end, work: Path, rerun: bool) -> Path:
    out = work / f"{name}_nx{nx}_t{t_end:g}"
    if (out / "result.h5").exists() and not rerun:
        try:
            if open_result(out).complete:
                return out
        except OSError:     # (an unreadable result: run it again)
            pass
    cmd = ["nice", "-n", "10", sys.executable, __file__, "--one", name, str(nx), str(t_end),
           str(out)]
    print("+", " ".join(cmd[3:]), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=os.environ)
    return out


def row(name, m, what):
    return (f"{name:<18} {m['mode']:+8.3%} {m['mode_nl']:+8.3%} {m['mode_zc']:+8.3%} "
            f"{m['first']:+8.3%} "
            f"{m['last']:+8.3%} {m['gauge']:+8.3%} "
            f"({m['gauge_n']:d}) {m['amp_mm']:6.2f} {m['decay_per_T']:6.3f}  {what}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=20)
    ap.add_argument("--t-end", type=float, default=6.0)
    ap.add_argument("--only", nargs="*", default=None, help="variants to run (default all)")
    ap.add_argument("--work", type=Path, default=Path("/tmp/standing_wave_study"))
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--sloshing", type=Path, default=None,
                    help="a stored sloshing_tank result to measure as well")
    ap.add_argument("--one", nargs=4, metavar=("NAME", "NX", "T_END", "OUT"),
                    help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        return _run_one(a.one[0], int(a.one[1]), float(a.one[2]), a.one[3])
    a.work.mkdir(parents=True, exist_ok=True)
    head = (f"{'variant':<18} {'mode':>8} {'mode_TK':>8} {'mode_zc':>8} {'1st half':>8} "
            f"{'2nd half':>8} "
            f"{'gauge':>8} (n) {'A mm':>6} "
            f"{'decay/T':>6}  what")
    print(f"period / T_linear - 1 (T = {sw.period():.5f} s)\n{head}")
    if a.sloshing is not None:
        m = measure(a.sloshing, after=4.5)
        print(row("sloshing_tank", m, f"{a.sloshing}, t >= 4.5 s"), flush=True)
        from sphsim.probes import read_probe
        _, data = read_probe(a.sloshing / "probes" / "wall_gauge.csv")
        sel = data[:, 1] >= 4.5
        Tp, tc = crossing_period(data[sel, 1], data[sel, 2])
        print(f"  its wall_gauge probe (every 0.01 s): {Tp / sw.period() - 1:+.3%} over "
              f"{len(tc) - 1} periods", flush=True)
    names = a.only if a.only is not None else list(VARIANTS)
    for name in names:
        what = VARIANTS[name][2]
        out = run_variant(name, nx=a.nx, t_end=a.t_end, work=a.work, rerun=a.rerun)
        print(row(f"{name} nx={a.nx}", measure(out), what), flush=True)


if __name__ == "__main__":
    main()
