"""Validation against analytic solutions and published data, and the one report.

Each validation runs a case at its stated resolution through the same driver as
``sphsim run`` (:func:`sphsim.runner.run_case`), compares the result with its reference and
returns a row: the figure of merit, the resolution, the wall-clock time. :func:`run_all`
runs them all and writes ``validation/report.md`` (with the figures it made), so anyone can
see at a glance how sphsim compares with published data. ``sphsim validate all`` and
``make validate`` call it.
"""
from __future__ import annotations

import io
import math
import time
from pathlib import Path

import numpy as np

from . import cases as _cases
from .io import open_result
from .config import ConfigError
from .runner import run_case

__all__ = ["VALIDATIONS", "run_all", "run_one"]


def _run(case, out, over, **kw):
    t0 = time.perf_counter()
    sim = run_case(case, out, overrides=over, overwrite=True, progress=False, **kw)
    return sim, time.perf_counter() - t0


def _channel(case, nx):
    def go(root: Path):
        from .cases import get
        out = root / f"{case}_nx{nx}"
        sim, wall = _run(case, out, {"nx": nx, "output_interval": 0.0225})
        mod = get(case)
        res = open_result(out)
        cfg = res.attrs["config"]
        um = mod.u_max(cfg) if case == "poiseuille" else cfg["V0"]
        worst = 0.0
        for i in range(res.n_frames):
            f = res.frame(i)
            if f["time"] == 0.0:
                # the initial condition is set, not computed; and at t = 0 the truncated
                # series is a Gibbs approximation of the step at the moving wall (couette:
                # 2 % of V0 at the top fluid particle with 400 terms), not the solution
                continue
            fl = f["kind"] == 0
            ex = mod.exact(f["position"][fl, 1], f["time"], nu=cfg["nu"], L=cfg["L"],
                           **({"F": cfg["F"]} if case == "poiseuille" else {"V0": cfg["V0"]}))
            worst = max(worst, float(np.abs(f["velocity"][fl, 0] - ex).max() / um))
        return {"validation": f"{case} start-up vs series (Morris et al. 1997)",
                "metric": "max abs(u − u_series) / u_max, every frame 0 < t ≤ 1",
                "value": f"{worst:.4f}", "target": "≤ 0.02", "pass": worst <= 0.02,
                "resolution": f"nx = {nx}, h = {cfg['h_over_dx']} dx, {cfg['wall']} walls",
                "wall_s": wall, "pss": sim.particle_steps_per_second}
    return go


def _decay_rate(res) -> float:
    """The kinetic energy's exponential decay rate over a result's frames (least squares
    on log KE against t)."""
    ke = [0.5 * np.sum(f["mass"] * np.sum(f["velocity"] ** 2, axis=1))
          for f in (res.frame(i) for i in range(res.n_frames))]
    return float(-np.polyfit(res.times, np.log(np.array(ke) / ke[0]), 1)[0])


def _taylor_green(nx):
    def go(root: Path):
        out = root / f"taylor_green_nx{nx}"
        sim, wall = _run("taylor_green", out, {"nx": nx, "output_interval": 0.05})
        res = open_result(out)
        rate = _decay_rate(res)
        re = res.attrs["config"]["re"]
        rel = rate / (16 * math.pi ** 2 / re) - 1
        return {"validation": "Taylor–Green decay, Re = 100 (analytic)",
                "metric": "KE decay rate / (16π²/Re) − 1, fit over 0 ≤ t ≤ 1",
                "value": f"{rel:+.4f}", "target": "within ±0.05", "pass": abs(rel) <= 0.05,
                "resolution": f"nx = {nx}, h = {res.attrs['config']['h_over_dx']} dx",
                "wall_s": wall, "pss": sim.particle_steps_per_second}
    return go


def _taylor_green3d(nx, flow="abc"):
    def go(root: Path):
        from .cases import taylor_green3d
        out = root / f"taylor_green3d_{flow}_nx{nx}"
        sim, wall = _run("taylor_green3d", out, {"nx": nx, "flow": flow,
                                                 "output_interval": 0.05})
        res = open_result(out)
        rate = _decay_rate(res)
        cfg = res.attrs["config"]
        exact = taylor_green3d.decay_rate(cfg["re"], flow)
        rel = rate / exact - 1
        return {"validation": f"3D decaying vortex ({flow}), Re = {cfg['re']:g} (exact)",
                "metric": f"KE decay rate / {exact:.4f} − 1, fit over 0 ≤ t ≤ {cfg['t_end']:g}",
                "value": f"{rel:+.4f}", "target": "within ±0.05", "pass": abs(rel) <= 0.05,
                "resolution": f"nx = {nx} (nx³ particles), h = {cfg['h_over_dx']} dx",
                "wall_s": wall, "pss": sim.particle_steps_per_second}
    return go


def _cavity3d(nx, t_end):
    def go(root: Path):
        from .cases import cavity3d
        out = root / f"cavity3d_nx{nx}"
        sim, wall = _run("cavity3d", out, {"nx": nx, "t_end": t_end})
        c = cavity3d.write_validation(out, stream=io.StringIO())
        return {"validation": "lid-driven cubic cavity Re = 100 (no reference copied)",
                "metric": "mid-plane (z = ½) vortex centre (x, y); min u on x = z = ½",
                "value": f"({c['vortex'][0]:.3f}, {c['vortex'][1]:.3f}); {c['u_min']:.3f} U",
                "target": "vortex turns with the lid", "pass": c["sense"] < 0,
                "resolution": f"nx = {nx}, t = {c['t']:.1f}", "wall_s": wall,
                "pss": sim.particle_steps_per_second,
                "figure": str((out / "cavity3d.png").relative_to(root))}
    return go


def _hydrostatic(case, nx, t_end):
    def go(root: Path):
        out = root / f"{case}_nx{nx}"
        sim, wall = _run(case, out, {"nx": nx, "t_end": t_end})
        res = open_result(out)
        f = res.frame(-1)
        cfg = res.attrs["config"]
        fl = f["kind"] == 0
        x = f["position"][fl]
        H, W = cfg["H"], cfg["W"]
        inner = (x[:, 1] > 0.15 * H) & (x[:, 1] < 0.8 * H)
        for k in [0] + ([2] if x.shape[1] == 3 else []):
            inner &= np.abs(x[:, k] - 0.5 * W) < 0.35 * W
        pe = cfg["rho0"] * cfg["g"] * (H - x[:, 1])
        err = float(np.abs(f["pressure"][fl] - pe)[inner].max() / (cfg["rho0"] * cfg["g"] * H))
        return {"validation": f"{case}: settled pressure vs ρ0 g (H − y)",
                "metric": "max abs(p − ρ0 g (H−y)) / (ρ0 g H), interior, last frame",
                "value": f"{err:.4f}", "target": "≤ 0.02", "pass": err <= 0.02,
                "resolution": f"nx = {nx}, t = {t_end}", "wall_s": wall,
                "pss": sim.particle_steps_per_second}
    return go


# issue 4's bars (RMS u, v): Re = 100: 0.006 at nx = 50, 0.004 at nx = 100; Re = 400:
# 0.01 at nx = 100; Re = 1000: no worse than PySPH's 0.055 / 0.051 at nx = 50, 0.02 at 100
_CAVITY_TARGETS = {(100, 50): (0.006, 0.006), (100, 100): (0.004, 0.004),
                   (400, 100): (0.01, 0.01), (1000, 50): (0.055, 0.051),
                   (1000, 100): (0.02, 0.02)}


def _cavity(re, nx, t_end, tag=""):
    targets = _CAVITY_TARGETS[(re, nx)]

    def go(root: Path):
        from .cases import cavity
        out = root / f"cavity_re{re}_nx{nx}{tag}"
        sim, wall = _run("cavity", out, {"nx": nx, "re": float(re), "t_end": t_end})
        c = cavity.write_validation(out, re=re, stream=io.StringIO())
        res = open_result(out)
        return {"validation": f"lid-driven cavity Re = {re} vs Ghia et al. (1982)",
                "metric": "RMS error of u(x=0.5) / v(y=0.5), units of U (max); J^γ over "
                          "fluid + walls [fluid only] {against the converged finite-"
                          "difference solution, where packaged: sphsim; Ghia}",
                "value": f"{c['rms_u']:.4f} / {c['rms_v']:.4f} ({max(c['max_u'], c['max_v']):.3f}) "
                         f"[{c['fluid_only']['rms_u']:.4f} / {c['fluid_only']['rms_v']:.4f}]"
                         + (" {%.4f / %.4f; Ghia %.4f / %.4f}" % tuple(
                             c["vs_converged"][k] for k in ("rms_u", "rms_v", "ghia_rms_u",
                                                            "ghia_rms_v"))
                            if c["vs_converged"] else ""),
                "target": " / ".join(f"≤ {t:g}" for t in targets),
                "pass": all(e <= t for e, t in zip((c["rms_u"], c["rms_v"]), targets)),
                "resolution": f"nx = {nx}, h = {res.attrs['config']['h_over_dx']} dx, "
                              f"t = {res.times[-1]:.1f}",
                "wall_s": wall, "pss": sim.particle_steps_per_second,
                "figure": str((out / f"cavity_re{re}.png").relative_to(root))}
    return go


def _dam_break(wall_model, nx, case="dam_break", diffusion=None):
    def go(root: Path):
        from .cases import dam_break
        over = {"nx": nx, "wall": wall_model, "t_end": 0.2}
        if diffusion is not None:
            over["density_diffusion"] = diffusion
        out = root / (f"{case}_{wall_model}_nx{nx}"
                      + ("" if diffusion is None else f"_{diffusion}"))
        sim, wall = _run(case, out, over, on_blowup="warn")
        s = dam_break.write_validation(out, stream=io.StringIO())
        cfg = open_result(out).attrs["config"]
        where = " (3D)" if case == "dam_break3d" else ""
        return {"validation": f"dam break{where}, {wall_model} walls, vs Martin & Moyce (1952)",
                "metric": "surge front Z/a, RMS (max) relative error for T ≤ 3",
                "value": f"{s['rms_rel']:.3f} ({s['max_rel']:.3f})", "target": "≤ 0.05",
                "pass": s["rms_rel"] <= 0.05,
                "resolution": f"nx = {nx} across a, δ-SPH {cfg['density_diffusion']}"
                              + (f", depth {cfg['depth']:g} a, z sides {cfg['z_sides']}"
                                 if where else ""),
                "wall_s": wall, "pss": sim.particle_steps_per_second,
                "figure": str((out / "dam_break_front.png").relative_to(root))}
    return go


def _case_rows(case, name):
    """A case's own ``validate`` (the case contract) on the run of its ``VALIDATIONS[name]``
    overrides, its rows joined into one report row."""
    def go(root: Path):
        mod = _cases.get(case)
        out = root / name
        sim, wall = _run(case, out, dict(mod.VALIDATIONS[name]))
        rows = mod.validate(out, stream=io.StringIO())
        return {"validation": rows[0]["validation"],
                "metric": "; ".join(r["metric"] for r in rows),
                "value": " / ".join(r["value"] for r in rows),
                "target": " / ".join(r["target"] for r in rows),
                "pass": all(r["pass"] for r in rows), "resolution": rows[0]["resolution"],
                "wall_s": wall, "pss": sim.particle_steps_per_second,
                **({"figure": rows[0]["figure"]} if rows[0].get("figure") else {})}
    return go


VALIDATIONS = {
    "poiseuille": _channel("poiseuille", 20),
    "couette": _channel("couette", 20),
    "taylor_green": _taylor_green(50),
    "hydrostatic": _hydrostatic("hydrostatic", 20, 3.0),
    "hydrostatic3d": _hydrostatic("hydrostatic3d", 10, 2.0),
    "taylor_green3d": _taylor_green3d(24),
    "dam_break_adami": _dam_break("adami", 40),
    "dam_break_lj": _dam_break("lj", 40),
    "dam_break_adami_no_diffusion": _dam_break("adami", 40, diffusion="none"),
    "dam_break3d_adami": _dam_break("adami", 16, "dam_break3d"),
    "cavity3d": _cavity3d(16, 10.0),
    "cavity_re100": _cavity(100, 50, 10.0),
    "cavity_re100_nx100": _cavity(100, 100, 10.0),
    "cavity_re400": _cavity(400, 100, 30.0),  # t = 20 is not steady at nx = 100
    "cavity_re1000": _cavity(1000, 50, 30.0),   # t = 30: the PySPH peer's time
    # at nx = 50 the kinetic energy still rises 2 % from t = 30 to 35 and is flat (−0.2 %)
    # from 35 to 40: the steady state Ghia's solution is, as at nx = 100
    "cavity_re1000_t40": _cavity(1000, 50, 40.0, "_t40"),
    "cavity_re1000_nx100": _cavity(1000, 100, 40.0),  # steady from t ≈ 35 at nx = 100
    # the cases written to the case contract: their own VALIDATIONS and validate()
    **{n: _case_rows(c, n) for c in ("elliptical_drop", "standing_wave")
       for n in _cases.get(c).VALIDATIONS},
}


# The peer's figures for the same comparisons: PySPH 1.0b2, measured on this project's
# machine by other programs than this module (not re-run by ``make validate``), each with
# the command or source that gave it. They are facts about another code, kept here the way
# the reference data are, so that the report shows both side by side.
PEERS = [
    ("cavity_re100", "PySPH 1.0b2 transport-velocity cavity (`pysph.examples.cavity`), "
     "nx = 50, t = 10, mean of its last 3 outputs", "0.0075 / 0.0063 (0.015)", "276 s, 2 threads",
     "issue 4 (measured with PySPH's own post-processing)"),
    ("cavity_re100_nx100", "the same, nx = 100, t = 10", "0.0083 / 0.0037", "1,859 s, 2 threads",
     "issue 4"),
    ("cavity_re1000", "the same, Re = 1000, nx = 50, t = 30", "0.055 / 0.051 (0.10)",
     "710 s, 2 threads", "issue 4"),
    ("cavity_re100", "the same example, nx = 50, t = 10, scored as sphsim scores its own "
     "(mean of the 11 frames of its last second, J^γ over fluid + solid) {against the "
     "converged solution}", "0.0048 / 0.0028 (0.009) {0.0062 / 0.0062}", "85 s, 2 threads",
     "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 50`, 2026-12-15"),
    ("cavity_re100_nx100", "the same, nx = 100", "0.0034 / 0.0032 (0.006) {0.0043 / 0.0029}",
     "629 s, 2 threads", "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 100`, "
     "2026-12-15"),
    ("dam_break_adami", "PySPH 1.0b2 `dam_break_2d` as shipped, scheme `aha` (Adami walls), "
     "dx = a/33; front = largest x [connected front]", "0.127 (0.171) [0.105 (0.128)]",
     "87 s, 1 thread", "`python benchmarks/vs_pysph_dam_break.py`, 2026-12-15"),
    ("dam_break_lj", "the same, scheme `wcsph` (Monaghan's WCSPH, artificial viscosity "
     "α = 0.1, dynamic boundary particles)", "0.137 (0.165) [0.137 (0.165)]", "12 s, 1 thread",
     "`python benchmarks/vs_pysph_dam_break.py`, 2026-12-15"),
]


def run_one(name: str, root="validation") -> dict:
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    row = VALIDATIONS[name](root)
    row["name"] = name
    return row


def run_all(root="validation", names=None, stream=None) -> Path:
    """Run the validations (all, or ``names``) and write ``root/report.md``."""
    import sys
    stream = stream or sys.stdout
    unknown = [n for n in (names or []) if n not in VALIDATIONS]
    if unknown:
        raise ConfigError(f"no validation named {unknown[0]!r} (known: "
                          f"{', '.join(VALIDATIONS)})")
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in names or VALIDATIONS:
        print(f"validating {name} ...", file=stream, flush=True)
        row = run_one(name, root)
        print(f"  {row['metric']}: {row['value']} (target {row['target']}) "
              f"{'PASS' if row['pass'] else 'MISS'}  [{row['wall_s']:.0f} s]",
              file=stream, flush=True)
        rows.append(row)
    lines = ["# sphsim validation report", "",
             "Every figure below was measured by `make validate` (`sphsim validate all`) on the "
             "machine that wrote this file; each run goes through the same driver as "
             "`sphsim run`.", "",
             "| validation | metric | sphsim | target | | resolution | wall s | M particle-steps/s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['validation']} | {r['metric']} | {r['value']} | {r['target']} | "
                     f"{'pass' if r['pass'] else '**miss**'} | {r['resolution']} | "
                     f"{r['wall_s']:.0f} | {r['pss'] / 1e6:.2f} |")
    done = {r["name"] for r in rows}
    peers = [p for p in PEERS if p[0] in done]
    if peers:
        lines += ["", "## The peer on the same comparisons (measured separately)", "",
                  "Not re-run by `make validate`: PySPH 1.0b2 on this machine, same metric, "
                  "same reference points.", "",
                  "| report row | PySPH run | PySPH | PySPH time | source |",
                  "|---|---|---|---|---|"]
        for name, what, value, secs, source in peers:
            lines.append(f"| {name} | {what} | {value} | {secs} | {source} |")
    figs = [r for r in rows if r.get("figure")]
    if figs:
        lines += ["", "## Figures", ""]
        for r in figs:
            lines += [f"### {r['validation']}", "", f"![{r['name']}]({r['figure']})", ""]
    path = root / "report.md"
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}", file=stream)
    return path
