"""How large a time step keeps sphsim's accuracy: the figures of merit at f × the automatic δt.

    nice python tools/timestep_study.py [--f 1,1.5,2,3] [--only cavity100,...] [--quick]
        [--repeats N] [--json PATH] [--out DIR]

The automatic step of these runs is the acoustic limit C h / (c0 + |u|max), C =
``CFL_ACOUSTIC`` (§3, :mod:`sphsim.integrators`), for ``poiseuille`` and ``couette`` the
viscous limit 0.125 h² / (3 s ν); each run here fixes δt = f × that step (``dt``, with
``accept_unstable_dt``, since f × δt may pass another limit) and is scored as its
validation scores it, one thread, one run at a time:

- ``cavity100``, ``cavity400``, ``cavity1000``: the lid-driven cavity at Re = 100 (t = 10),
  400 and 1000 (t = 30), nx = 50 — the primary score (the fluid particles against the
  converged solution, frames of the last second), RMS u / v in units of U;
- ``dam_break``: nx = 40, Adami walls — the surge front on Martin & Moyce's clock, RMS
  relative error over their Table 2, and the clock shift;
- ``taylor_green``: Re = 100, nx = 50, t = 1 — the kinetic-energy decay rate against
  16π²/Re;
- ``poiseuille``, ``couette``: nx = 20 — the largest error against the series solution,
  over every frame, relative to u_max.

The particle motion is chaotic: two runs whose steps differ in the ninth digit end in
different particle configurations, and a figure such as the cavity's primary score moves
between them by a few percent of itself. ``--repeats N`` runs each factor N times, the
i-th with δt × (1 + i · 1e-9) — a perturbation far below every physical scale — and
reports the mean and the spread (max − min) of each figure: the spread at f = 1 is the
noise floor against which a change with f means something.

Prints a Markdown table with each figure's change against f = 1; ``--json`` keeps the
numbers.
"""
from __future__ import annotations

import argparse
import io
import json
import math
import sys
import tempfile
import time
from pathlib import Path

RUNS = {   # name: (case, overrides) — the validation runs' parameters at nx = 50 / 40
    "cavity100": ("cavity", {"nx": 50, "re": 100.0, "t_end": 10.0}),
    "cavity400": ("cavity", {"nx": 50, "re": 400.0, "t_end": 30.0}),
    "cavity1000": ("cavity", {"nx": 50, "re": 1000.0, "t_end": 30.0}),
    "dam_break": ("dam_break", {"nx": 40, "wall": "adami", "t_end": 0.2}),
    "taylor_green": ("taylor_green", {"nx": 50, "output_interval": 0.05}),
    "poiseuille": ("poiseuille", {"nx": 20, "output_interval": 0.0225}),
    "couette": ("couette", {"nx": 20, "output_interval": 0.0225}),
}
QUICK = {"cavity100": {"nx": 20, "t_end": 1.0}, "cavity400": {"nx": 20, "t_end": 1.0},
         "cavity1000": {"nx": 20, "t_end": 1.0}, "dam_break": {"nx": 12, "t_end": 0.1},
         "taylor_green": {"nx": 20, "t_end": 0.2}, "poiseuille": {"nx": 10},
         "couette": {"nx": 10}}


def auto_dt(case: str, over: dict) -> float:
    from sphsim.runner import configure
    mod, cfg = configure(case, overrides=over)
    return float(mod.build(cfg).dt)


def score(name: str, case: str, out: Path, over: dict) -> dict:
    """The run's figures of merit, as its validation computes them."""
    if case == "cavity":
        from sphsim.cases import cavity
        p = cavity.write_validation(out, re=over["re"], stream=io.StringIO())["primary"]
        return {"rms_u": p["rms_u"], "rms_v": p["rms_v"]}
    if case == "dam_break":
        from sphsim.cases import dam_break
        st = dam_break.write_validation(out, stream=io.StringIO())
        if "their_clock" not in st:
            return {}
        return {"rms": st["their_clock"]["rms_rel"], "shift": st["their_clock"]["shift"]}
    if case in ("poiseuille", "couette"):
        from sphsim.cases import get
        rows = get(case).validate(out, stream=io.StringIO())
        return {"max_err": float(rows[0]["value"])}
    from sphsim.cases.taylor_green import decay_rate_of
    from sphsim.io import open_result
    res = open_result(out)
    return {"decay_error": decay_rate_of(res) / (16 * math.pi ** 2 / res.attrs["config"]["re"])
            - 1}


def measure(name: str, f: float, root: Path, quick: bool, repeat: int = 0) -> dict:
    from sphsim.runner import run_case
    case, over = RUNS[name]
    over = {**over, **(QUICK[name] if quick else {})}
    dt0 = auto_dt(case, over)
    run_over = {**over, "dt": f * dt0 * (1.0 + repeat * 1e-9), "accept_unstable_dt": True}
    out = root / f"{name}_f{f:g}_r{repeat}"
    t0 = time.perf_counter()
    sim = run_case(case, out, overrides=run_over, overwrite=True, progress=False,
                   threads=1, stream=io.StringIO(), checkpoint_seconds=None)
    wall = time.perf_counter() - t0
    row = {"run": name, "f": f, "repeat": repeat, "dt": f * dt0, "steps": int(sim.steps_taken),
           "stop": sim.stop_reason, "wall_s": round(wall, 1)}
    if not (sim.stop_reason or "").startswith(("blow-up", "interrupted")):
        row.update(score(name, case, out, over))
    return row


KEYS = ("rms_u", "rms_v", "rms", "shift", "decay_error", "max_err")


def merged(rows: list[dict]) -> list[dict]:
    """One row per (run, f): each figure's mean over the repeats, its spread (max − min)
    under ``<key>_spread``, the repeats' count, the mean wall time; the stop of the first
    repeat that did not reach its end, else the first's."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["run"], r["f"]), []).append(r)
    out = []
    for (run, f), rs in groups.items():
        m = {"run": run, "f": f, "dt": rs[0]["dt"], "steps": rs[0]["steps"], "n": len(rs),
             "wall_s": sum(r["wall_s"] for r in rs) / len(rs),
             "stop": next((r["stop"] for r in rs if not str(r["stop"]).startswith("end")),
                          rs[0]["stop"])}
        for k in KEYS:
            v = [r[k] for r in rs if k in r]
            if len(v) == len(rs):
                m[k] = sum(v) / len(v)
                m[k + "_spread"] = max(v) - min(v)
        out.append(m)
    return out


def table(rows: list[dict]) -> str:
    rows = merged(rows)
    base = {r["run"]: r for r in rows if r["f"] == 1.0}
    lines = ["| run | f | δt | steps | wall s | runs | figures: mean [spread] (change of the "
             "mean against f = 1) | stop |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = base.get(r["run"], {})
        figs = []
        for k in KEYS:
            if k in r:
                ch = (f" ({(r[k] - b[k]) / abs(b[k]):+.1%})" if k in b and b[k] and r["f"] != 1
                      else "")
                sp = f" [{r[k + '_spread']:.4f}]" if r["n"] > 1 else ""
                figs.append(f"{k} {r[k]:+.4f}{sp}{ch}")
        lines.append(f"| {r['run']} | {r['f']:g} | {r['dt']:.3g} | {r['steps']} | "
                     f"{r['wall_s']:.0f} | {r['n']} | {'; '.join(figs) or '—'} | "
                     f"{r['stop']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--f", default="1,1.5,2,3", help="factors of the automatic step")
    ap.add_argument("--only", default=",".join(RUNS), help="runs, comma-separated")
    ap.add_argument("--quick", action="store_true", help="small sizes: a smoke run")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs per factor, δt perturbed by 1e-9 × i: the noise floor")
    ap.add_argument("--json", help="write the rows here")
    ap.add_argument("--out", help="keep the runs here (default: a temporary directory)")
    a = ap.parse_args(argv)
    factors = [float(v) for v in a.f.split(",")]
    names = a.only.split(",")
    unknown = [n for n in names if n not in RUNS]
    if unknown:
        print(f"timestep_study: unknown run {unknown[0]!r} (known: {', '.join(RUNS)})",
              file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(a.out or tmp)
        for name in names:
            for f, i in [(f, i) for f in factors for i in range(max(1, a.repeats))]:
                rows.append(measure(name, f, root, a.quick, i))
                print(json.dumps(rows[-1]), flush=True)
                if a.json:
                    Path(a.json).write_text(json.dumps(rows, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
