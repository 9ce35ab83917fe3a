"""Validation against exact, converged and published solutions, and the one report.

Every case that has a reference says which runs validate it (its ``validations``: row name →
parameters) and how a result compares with the reference (its ``validate``,
:mod:`sphsim.case`). This module only runs them through the same driver as ``sphsim run``
(:func:`sphsim.runner.run_case`), adds the wall-clock time and the speed to each row, and
writes ``validation/report.md`` (with the figures the cases made). ``sphsim validate all``
and ``make validate`` call :func:`run_all`.
"""
from __future__ import annotations

import io
import time
from pathlib import Path

from .case import find, names as case_names
from .config import ConfigError
from .runner import run_case

__all__ = ["validations", "run_all", "run_one", "run_validation", "stopped_early"]


def validations(files=()) -> dict:
    """Every validation run of every case found by name, and of the case ``files`` (case
    files or modules, by path): row name → (case, parameters)."""
    out = {}
    for name in [*case_names(), *map(str, files)]:
        case = find(name)
        for row, over in case.validations.items():
            out[row] = (case, over)
    return out


def run_validation(case, out: Path, overrides: dict, *, name: str, stream=None,
                   **run_kw) -> list[dict]:
    """Run ``case`` with ``overrides`` into ``out`` and return its ``validate`` rows, each
    with the row ``name``, the wall-clock time and the particle-steps per second."""
    t0 = time.perf_counter()
    kw = {**case.validation_run, **run_kw}
    sim = run_case(case, out, overrides=overrides, overwrite=True, progress=False, **kw)
    wall = time.perf_counter() - t0
    rows = case.validate(out, stream=stream or io.StringIO())
    early = stopped_early(sim.stop_reason)
    for r in rows:
        r.update(name=name, wall_s=wall, pss=sim.particle_steps_per_second,
                 stopped=sim.stop_reason)
        if early:   # a run that did not reach its end validates nothing
            r["pass"] = False
            r["value"] = f"{r['value']} (run stopped: {sim.stop_reason})"
    return rows


def stopped_early(reason: str | None) -> bool:
    """Whether a run's stop ``reason`` means it did not reach its planned end (a blow-up
    or an interruption), so that its figures are not a result."""
    r = reason or ""
    return r == "interrupted" or r.startswith("blow-up")


# The peer's figures for the same comparisons: PySPH 1.0b2, measured on this project's
# machine by other programs than this module (not re-run by ``make validate``), each with
# the command or source that gave it. They are facts about another code, kept here the way
# the reference data are, so that the report shows both side by side.
PEERS = [
    ("cavity_re100", "PySPH 1.0b2 transport-velocity cavity (`pysph.examples.cavity`), "
     "nx = 50, t = 10, mean of its last 3 outputs", "0.0075 / 0.0063 (0.015)", "276 s, 2 threads",
     "PySPH's own post-processing of its output"),
    ("cavity_re100_nx100", "the same, nx = 100, t = 10", "0.0083 / 0.0037", "1,859 s, 2 threads",
     "PySPH's own post-processing of its output"),
    ("cavity_re1000", "the same, Re = 1000, nx = 50, t = 30", "0.055 / 0.051 (0.10)",
     "710 s, 2 threads", "PySPH's own post-processing of its output"),
    ("cavity_re100", "the same example, nx = 50, t = 10, scored as sphsim scores its own "
     "(mean of the 11 frames of its last second, J^γ over fluid + solid) {against the "
     "converged solution}", "0.0048 / 0.0028 (0.009) {0.0062 / 0.0062}", "85 s, 2 threads",
     "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 50`"),
    ("cavity_re100_nx100", "the same, nx = 100", "0.0034 / 0.0032 (0.006) {0.0043 / 0.0029}",
     "629 s, 2 threads", "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 100`"),
    ("dam_break_adami", "PySPH 1.0b2 `dam_break_2d` as shipped, scheme `aha` (Adami walls), "
     "dx = a/33; front = largest x [connected front]", "0.127 (0.171) [0.105 (0.128)]",
     "87 s, 1 thread", "`python benchmarks/vs_pysph_dam_break.py`"),
    ("dam_break_lj", "the same, scheme `wcsph` (Monaghan's WCSPH, artificial viscosity "
     "α = 0.1, dynamic boundary particles)", "0.137 (0.165) [0.137 (0.165)]", "12 s, 1 thread",
     "`python benchmarks/vs_pysph_dam_break.py`"),
]


def run_one(name: str, root="validation", stream=None, files=()) -> list[dict]:
    """The rows of the validation run ``name`` (a key of :func:`validations`)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    case, over = validations(files)[name]
    return run_validation(case, root / name, over, name=name, stream=stream)


def run_all(root="validation", names=None, stream=None, files=()) -> tuple[Path, list[dict]]:
    """Run the validations (all, or ``names``) and write ``root/report.md``. A run that
    stopped before its end (a blow-up) makes every row of it a miss, with the reason.
    Returns the report's path and its rows."""
    import sys
    stream = stream or sys.stdout
    known = validations(files)
    unknown = [n for n in (names or []) if n not in known]
    if unknown:
        raise ConfigError(f"no validation named {unknown[0]!r} (known: "
                          f"{', '.join(known)})")
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in names or known:
        print(f"validating {name} ...", file=stream, flush=True)
        for row in run_one(name, root, files=files):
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
    return path, rows
