"""Validation against exact, converged and published solutions, and the one report.

Every case that has a reference says which runs validate it (its ``validations``: row name →
parameters) and how a result compares with the reference (its ``validate``,
:mod:`sphsim.case`). This module only runs them through the same driver as ``sphsim run``
(:func:`sphsim.runner.run_case`), adds the wall-clock time and the speed to each row, and
writes ``validation/report.md`` (with the figures the cases made). ``sphsim validate all``
and ``make validate`` call :func:`run_all`.

Each validation also keeps its rows in its own directory (``rows.json``, :data:`ROWS_FILE`:
the rows, when and by which source they were scored, on which machine), so that a report
written after running some of the validations (``sphsim validate all --only …``) still
shows the others, each marked with the date of the run that measured it.
"""
from __future__ import annotations

import io
import json
import time
from pathlib import Path

from .case import find, names as case_names
from .config import ConfigError
from .runner import run_case, source_revision

__all__ = ["validations", "run_all", "run_one", "run_validation", "reusable", "write_report",
           "stopped_early", "stored_rows", "PRIMARY", "ROWS_FILE"]

ROWS_FILE = "rows.json"   # a validation's scored rows, in its output directory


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
                   reuse: bool = False, **run_kw) -> list[dict]:
    """Run ``case`` with ``overrides`` into ``out`` and return its ``validate`` rows, each
    with the row ``name``, the wall-clock time and the particle-steps per second. With
    ``reuse``, a result already in ``out`` that :func:`reusable` accepts is scored as it
    is, its rows marked with the date and source of the run that made it."""
    stored = reusable(case, out, overrides) if reuse else None
    if stored is not None:
        run = stored.attrs.get("run") or {}
        rows = case.validate(out, stream=stream or io.StringIO())
        for r in rows:
            r.update(name=name, wall_s=run.get("elapsed_s"),
                     pss=run.get("particle_steps_per_second"), stopped=run.get("stop_reason"),
                     stored=run.get("finished") or _modified(out), source=run.get("source"))
        _keep_rows(out, rows)
        return rows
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
    _keep_rows(out, rows)
    return rows


def _keep_rows(out: Path, rows: list[dict]) -> None:
    """Write ``out/rows.json``: the rows, with when, from which source and where."""
    doc = {"written": _now(), "source": source_revision(), "machine": _machine(),
           "rows": rows}
    tmp = Path(out) / (ROWS_FILE + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, default=_plain_value) + "\n")
    tmp.replace(Path(out) / ROWS_FILE)


def _plain_value(v):
    """A NumPy scalar as its Python number, anything else (a path) as its text."""
    return v.item() if hasattr(v, "item") else str(v)


def stored_rows(out: Path) -> dict | None:
    """The ``rows.json`` of a validation's directory (:func:`_keep_rows`), or None."""
    try:
        return json.loads((Path(out) / ROWS_FILE).read_text())
    except (OSError, ValueError):
        return None


def reusable(case, out: Path, overrides: dict):
    """The result in ``out`` (a :class:`~sphsim.io.Result`) if it can stand for the run
    ``case`` with ``overrides`` would make: complete, ended as its parameters say
    (:func:`_reached_end`), and recorded with the same parameters (``Case.run_parameters``;
    an automatic default, left ``None``, matches the value it was derived to); otherwise
    None. The code that made it is not checked: a result records its source
    (``attrs["run"]["source"]``) and the report shows it."""
    from .io import OutputError, open_result
    from .runner import configure
    try:
        res = open_result(out)
    except OutputError:
        return None
    _, cfg = configure(case, overrides=overrides)
    if not (res.complete and _reached_end(res, case.end_time(cfg))):
        return None
    return res if _same_parameters(_plain(case.run_parameters(cfg)),
                                   case.run_parameters(res.attrs["config"])) else None


def _reached_end(res, t_end: float | None) -> bool:
    """Whether the run ended as its parameters say (at its end time, or by its case's
    own criterion such as a steady state), not at a --steps limit, a blow-up or an
    interruption; a result that does not record its stop reason must reach ``t_end``
    (where the parameters leave the end time to the case, it cannot be told: no)."""
    run = res.attrs.get("run")
    if run is not None:
        reason = run.get("stop_reason") or ""
        return bool(reason) and not (stopped_early(reason) or reason.startswith("step limit"))
    return t_end is not None and res.n_frames > 0 and res.times[-1] >= t_end * (1 - 1e-9)


def _plain(cfg: dict) -> dict:
    """``cfg`` as a result records it (:func:`sphsim.io.attrs._to_json`, read back)."""
    import json
    from .io.attrs import _to_json
    return json.loads(_to_json(cfg, "config"))


def _same_parameters(asked, stored) -> bool:
    if asked is None:   # an automatic default: whatever it was derived to
        return True
    if isinstance(asked, dict):
        return (isinstance(stored, dict) and asked.keys() == stored.keys()
                and all(_same_parameters(asked[k], stored[k]) for k in asked))
    if isinstance(asked, list):
        return (isinstance(stored, list) and len(asked) == len(stored)
                and all(_same_parameters(a, b) for a, b in zip(asked, stored)))
    return asked == stored


def _modified(out: Path) -> str:
    """When the result in ``out`` was last written (UTC), for a result that does not
    record when its run finished."""
    from datetime import datetime, timezone
    from .io.files import RESULT_FILE
    t = (Path(out) / RESULT_FILE).stat().st_mtime
    return datetime.fromtimestamp(t, timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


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
     "(its frames every 0.01 s in the last second, 101; J^γ over fluid + solid against Ghia "
     "{against the converged solution} [sphsim's primary score: its fluid particles within "
     "0.75 dx of each centreline against the converged solution])",
     "0.0062 / 0.0024 (0.011) {0.0077 / 0.0054} [0.0063 / 0.0056]",
     "179 s, 2 threads, the dense output included (85 s with output every 0.1 s)",
     "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 50`"),
    ("cavity_re100_nx100", "the same, nx = 100", "0.0025 / 0.0032 (0.006) {0.0036 / 0.0033} "
     "[0.0033 / 0.0037]", "1,970 s, 2 threads, the dense output included",
     "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 100`"),
    ("cavity_re100", "the same example, nx = 50, t = 10, one thread, run alternately with "
     "sphsim's cavity by the time-to-solution benchmark on an AMD EPYC host (sphsim: "
     "0.0016 / 0.0017 in 26.5 s) [sphsim's primary score]", "[0.0063 / 0.0056]",
     "234 s, 1 thread, the dense output included",
     "`python benchmarks/vs_pysph_time_to_solution.py --threads 1`"),
    ("cavity_re100_nx100", "the same, nx = 100, one thread, after sphsim's cavity at nx = 100 "
     "on the same AMD EPYC host, each beside one other one-thread job (sphsim: 0.0008 / "
     "0.0008 in 292 s) [sphsim's primary score]", "[0.0033 / 0.0037]",
     "2,131 s, 1 thread, the dense output included",
     "`python benchmarks/vs_pysph_time_to_solution.py --threads 1 --sphsim-nx 100 "
     "--pysph-nx 100`"),
    ("cavity_re1000", "the same example, Re = 1000, nx = 50, t = 30, one thread, scored as "
     "sphsim scores its own (J^γ against Ghia {against the converged solution} [sphsim's "
     "primary score]; sphsim at t = 30: 0.0409 / 0.0314 in 94 s)",
     "0.0542 / 0.0474 (0.10) {0.0542 / 0.0567} [0.0430 / 0.0331]",
     "767 s, 1 thread, the dense output included",
     "`python benchmarks/vs_pysph_cavity_accuracy.py --nx 50 --re 1000 --tf 30 --threads 1`"),
    ("dam_break_adami", "PySPH 1.0b2 `dam_break_2d` as shipped, scheme `aha` (Adami walls), "
     "dx = a/33; front = largest x [connected front]: on Martin & Moyce's clock (shifted to "
     "Z = 1.44 at T = 1.19), Table 2, 1.43 ≤ T ≤ 3.33, RMS (max) {shift}; raw clock, T ≤ 3",
     "their clock 0.049 (0.068) [0.060 (0.077)] {+0.276}; raw 0.127 (0.171) [0.105 (0.128)]",
     "131 s, 1 thread (AMD EPYC)", "`python benchmarks/vs_pysph_dam_break.py`"),
    ("dam_break_lj", "the same, scheme `wcsph` (Monaghan's WCSPH, artificial viscosity "
     "α = 0.1, dynamic boundary particles)",
     "their clock 0.029 (0.041) [0.029 (0.041)] {+0.274}; raw 0.137 (0.165) [0.137 (0.165)]",
     "30 s, 1 thread (AMD EPYC)", "`python benchmarks/vs_pysph_dam_break.py`"),
]


def run_one(name: str, root="validation", stream=None, files=(), reuse=False) -> list[dict]:
    """The rows of the validation run ``name`` (a key of :func:`validations`)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    case, over = validations(files)[name]
    return run_validation(case, root / name, over, name=name, stream=stream, reuse=reuse)


def run_all(root="validation", names=None, stream=None, files=(),
            reuse=False) -> tuple[Path, list[dict]]:
    """Run the validations (all, or ``names``) and write ``root/report.md``
    (:func:`write_report`). A run that stopped before its end (a blow-up) makes every row
    of it a miss, with the reason. ``reuse``: score a stored result instead of running
    again where :func:`reusable` accepts it. Returns the report's path and its rows."""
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
        for row in run_one(name, root, files=files, reuse=reuse):
            how = (f"stored run of {row['stored']}" if row.get("stored")
                   else f"{row['wall_s']:.0f} s")
            print(f"  {row['metric']}: {row['value']} (target {row['target']}) "
                  f"{'PASS' if row['pass'] else 'MISS'}  [{how}]", file=stream, flush=True)
            rows.append(row)
    earlier, not_run = [], []
    for n in known:
        if n in (names or known):
            continue
        doc = stored_rows(root / n)
        if doc is None:
            not_run.append(n)
            continue
        for r in doc["rows"]:
            earlier.append({**r, "earlier": doc["written"], "source": doc.get("source"),
                            "machine": doc.get("machine")})
    path = write_report(root, rows + earlier, not_run=not_run)
    print(f"wrote {path}", file=stream)
    return path, rows


# The kinds of reference a row compares with (its "reference"), and where the report
# puts them: the primary scores are those against exact, theoretical and converged
# solutions; published experiments and tables follow as a column of the literature.
PRIMARY = ("exact", "theory", "converged")


def write_report(root: Path, rows: list[dict], not_run=()) -> Path:
    """``root/report.md``: one table of the primary scores (rows against exact, theoretical
    and converged references), then the rows against published data and those without a
    reference, the peer's figures, the runs scored from stored results, the rows kept from
    earlier runs (``earlier``: when they were scored), the validations ``not_run`` for this
    report, the figures."""
    head = ["| validation | reference | metric | sphsim | target | | resolution | wall s | "
            "M particle-steps/s |", "|---|---|---|---|---|---|---|---|---|"]
    primary = [r for r in rows if r.get("reference") in PRIMARY]
    other = [r for r in rows if r.get("reference") not in PRIMARY]
    lines = ["# sphsim validation report", "",
             "Every figure below was measured by `make validate` (`sphsim validate all`) on the "
             "machine that wrote this file; each run goes through the same driver as "
             "`sphsim run`. Wall s: from the command's start (set-up and compilation "
             "included) to the result's close.", "", f"Machine: {_machine()}", "",
             f"Written: {_now()}, from {source_revision()}.", ""]
    if primary:
        lines += ["## Against exact, theoretical and converged solutions", "", *head,
                  *map(_table_row, primary), ""]
    if other:
        lines += ["## Against published data, and checks without a reference", "", *head,
                  *map(_table_row, other), ""]
    lines += _peers_section({r["name"] for r in rows})
    stored = {r["name"]: r for r in rows if r.get("stored") and not r.get("earlier")}
    if stored:
        lines += ["## Scored from stored runs", "",
                  "Rows marked † were scored from a complete result already in the output "
                  "directory, made with the same parameters (`sphsim validate all --reuse`):",
                  "", "| run | finished (UTC) | source |", "|---|---|---|"]
        lines += [f"| {n} | {r['stored']} | {r.get('source') or 'not recorded'} |"
                  for n, r in stored.items()]
        lines.append("")
    earlier = {r["name"]: r for r in rows if r.get("earlier")}
    if earlier:
        lines += ["## Kept from earlier runs", "",
                  "Rows marked ‡ were not run for this report: they are the rows of the "
                  "last run of that validation, kept in its directory (`rows.json`):", "",
                  "| run | scored (UTC) | source | machine |", "|---|---|---|---|"]
        lines += [f"| {n} | {r['earlier']} | {r.get('source') or 'not recorded'} | "
                  f"{r.get('machine') or 'not recorded'} |" for n, r in earlier.items()]
        lines.append("")
    if not_run:
        lines += ["## Not run for this report", "",
                  "These validations are not in the tables above (`sphsim validate NAME` "
                  "runs one): " + ", ".join(f"`{n}`" for n in not_run) + ".", ""]
    figs = list({r["figure"]: r for r in rows if r.get("figure")}.values())   # each once
    if figs:
        lines += ["## Figures", ""]
        for r in figs:
            lines += [f"### {r['validation']}", "", f"![{r['name']}]({r['figure']})", ""]
    path = Path(root) / "report.md"
    path.write_text("\n".join(lines).rstrip("\n") + "\n")
    return path


def _machine() -> str:
    """The processor's model name and the core count, as the report's machine line."""
    import os
    import platform
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def _now() -> str:
    from datetime import datetime, timezone
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _table_row(r: dict) -> str:
    wall = "—" if r.get("wall_s") is None else f"{r['wall_s']:.0f}"
    pss = "—" if not r.get("pss") else f"{r['pss'] / 1e6:.2f}"
    mark = " ‡" if r.get("earlier") else " †" if r.get("stored") else ""
    return (f"| {r['validation']} | {r.get('reference', '—')} | {r['metric']} | {r['value']} "
            f"| {r['target']} | {'pass' if r['pass'] else '**miss**'} | {r['resolution']} | "
            f"{wall}{mark} | {pss} |")


def _peers_section(done: set) -> list[str]:
    peers = [p for p in PEERS if p[0] in done]
    if not peers:
        return []
    lines = ["## The peer on the same comparisons (measured separately)", "",
             "Not re-run by `make validate`: PySPH 1.0b2 on this machine, same metric, "
             "same reference points.", "",
             "| report row | PySPH run | PySPH | PySPH time | source |",
             "|---|---|---|---|---|"]
    lines += [f"| {name} | {what} | {value} | {secs} | {source} |"
              for name, what, value, secs, source in peers]
    return lines + [""]
