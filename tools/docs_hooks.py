"""MkDocs hooks for sphsim's documentation: the pages that must not go stale are generated
while ``make docs`` builds the site, from the code and the recorded results.

A page asks for a generated block with a marker line of its own:

``<!-- sphsim:cli -->``
    every command and option of ``sphsim``, from the argparse parser of :mod:`sphsim.cli`;
``<!-- sphsim:cases -->``
    every case in :data:`sphsim.cases.REGISTRY` with its ``PARAMS``;
``<!-- sphsim:validation -->``
    the tables of ``validation/report.md`` (written by ``make validate``), its figures;
``<!-- sphsim:performance -->``
    the tables of ``benchmarks/results/latest.json`` (written by ``make bench``).

An option of the command line that has neither a ``help`` text in the parser nor an entry
in :data:`OPTION_DOCS`, or an entry that names no option, is a warning, and ``mkdocs build
--strict`` fails on it: the reference cannot silently fall behind the parser.

In the reference pages, "§N" (and a docstring's "equations.md §N") becomes a link to §N of
the method page.
"""
from __future__ import annotations

import argparse
import datetime
import json
import logging
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
log = logging.getLogger("mkdocs.plugins.sphsim_docs")

MARKER = re.compile(r"^<!-- sphsim:(\w+) -->$", re.M)

# What the parser does not say about an option (argparse has no help text for these).
# Keys: "--option" for every command that has it, or "command --option" for one.
OPTION_DOCS: dict[str, str] = {}


# What a command's one-line help does not say.
COMMAND_NOTES = {
    "run": "`sphsim run CASE --help` prints that case's parameters, defaults and units "
           "(the [case reference](cases.md) has them all). Configuration is layered: the "
           "case's defaults, then `--config FILE.toml`, then each `--set KEY=VALUE`; an "
           "unknown key, a wrong type or a value out of range is refused with one line on "
           "stderr and exit code 2, before anything is written.",
    "resume": "Continues from `DIR/checkpoint.h5` to the run's own end, or to a new "
              "`--t-end` / `--steps` (both counted from the run's start). Frames written "
              "after the checkpoint's step are dropped first, so the result is the one an "
              "uninterrupted run writes.",
    "validate": "`sphsim validate cavity` runs the cavity at `--re` and compares its "
                "centrelines with Ghia et al. (1982) and the converged solution; "
                "`dam_break` compares the surge front with Martin & Moyce (1952). For these "
                "two the case options (`--nx`, `--t-end`, `--set`, …) apply. `all` runs "
                "every validation of the report and writes `OUT/report.md`; a name of the "
                "report (such as `cavity_re100_nx100` or `taylor_green3d`) runs that one at "
                "its stated resolution; for these the case options are not used.",
    "info": "Prints the case, its configuration, the particle count, the frames and their "
            "times, whether the run completed and whether it can be resumed.",
}


# --------------------------------------------------------------------------------------
# the command line


def _subcommands(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            return [(name, sp, helps.get(name, "")) for name, sp in action.choices.items()]
    return []


def _option_doc(cmd: str, action, used: set) -> str:
    name = action.option_strings[-1] if action.option_strings else action.dest
    for key in (f"{cmd} {name}", name):
        if key in OPTION_DOCS:
            used.add(key)
            extra = OPTION_DOCS[key]
            return f"{action.help}; {extra}" if action.help else extra
    if action.help and action.help != argparse.SUPPRESS:
        return action.help
    log.warning("sphsim docs: option '%s' of 'sphsim %s' has no help text in sphsim.cli "
                "and no entry in tools/docs_hooks.py OPTION_DOCS", name, cmd)
    return ""


def _option_form(action) -> str:
    if not action.option_strings:
        return f"`{action.metavar or action.dest.upper()}`"
    forms = ", ".join(f"`{o}`" for o in action.option_strings)
    if action.nargs == 0:
        return forms
    if action.choices:
        return f"{forms} `{{{','.join(map(str, action.choices))}}}`"
    meta = action.metavar or action.dest.upper()
    return f"{forms} `{meta}`"


def _default(action) -> str:
    if action.nargs == 0 or action.default in (None, [], argparse.SUPPRESS):
        return ""
    return f"`{action.default}`"


def cli_markdown() -> str:
    from sphsim import cli
    parser = cli.build_parser()
    used: set = set()
    out = [f"`sphsim` — {parser.description}", "", "```text", parser.format_usage().strip(),
           "```", "", "| command | what it does |", "|---|---|"]
    subs = _subcommands(parser)
    for name, _, helptext in subs:
        out.append(f"| [`{name}`](#sphsim-{name}) | {helptext} |")
    out += ["", "`sphsim --version` prints the version."]
    exit_doc = cli.__doc__.split("Exit codes:", 1)[1].strip() if "Exit codes:" in (
        cli.__doc__ or "") else ""
    if exit_doc:
        out += ["", "Exit codes: " + " ".join(exit_doc.replace("``", "`").split())]
    out.append("")
    names = {n for n, _, _ in subs}
    for key in sorted(set(COMMAND_NOTES) - names):
        log.warning("sphsim docs: COMMAND_NOTES entry '%s' names no command", key)
    for name, sp, helptext in subs:
        out += [f"## sphsim {name} {{#sphsim-{name}}}", "", helptext[:1].upper() + helptext[1:] +
                ".", ""]
        if name in COMMAND_NOTES:
            out += [COMMAND_NOTES[name], ""]
        out += ["```text", sp.format_usage().strip(), "```", ""]
        rows = [a for a in sp._actions if not isinstance(a, argparse._HelpAction)]
        if rows:
            out += ["| argument | default | meaning |", "|---|---|---|"]
            for a in rows:
                out.append(f"| {_option_form(a)} | {_default(a)} | "
                           f"{_option_doc(name, a, used).replace('|', '&#124;')} |")
            out.append("")
    for key in sorted(set(OPTION_DOCS) - used):
        log.warning("sphsim docs: OPTION_DOCS entry '%s' names no option of the parser", key)
    return "\n".join(out)


# --------------------------------------------------------------------------------------
# the cases


def _range(p) -> str:
    if p.choices:
        return " · ".join(f"`{c}`" for c in p.choices)
    if p.type not in ("float", "int"):
        return ""
    lo = hi = ""
    if p.lo is not None:
        lo = f"{'>' if p.lo_open else '≥'} {p.lo:g}"
    if p.hi is not None:
        hi = f"{'<' if p.hi_open else '≤'} {p.hi:g}"
    return ", ".join(s for s in (lo, hi) if s)


def _value(v) -> str:
    if v is None:
        return "auto"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return ",".join(f"{c:g}" for c in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def cases_markdown() -> str:
    from sphsim import cases
    names = cases.names()
    out = ["| case | what it is |", "|---|---|"]
    for n in names:
        out.append(f"| [`{n}`](#case-{n}) | {cases.get(n).DESCRIPTION} |")
    out.append("")
    for n in names:
        mod = cases.get(n)
        out += [f"## {n} {{#case-{n}}}", "", mod.DESCRIPTION[:1].upper() + mod.DESCRIPTION[1:] +
                ".", "", f"`sphsim run {n} --out DIR` · module `{mod.__name__}`", "",
                "| parameter | default | unit | accepts | meaning |", "|---|---|---|---|---|"]
        for p in mod.PARAMS:
            out.append(f"| `{p.name}` | `{_value(p.default)}` | {p.unit} | {_range(p)} | "
                       f"{p.doc.replace('|', '&#124;')} |")
        vals = getattr(mod, "VALIDATIONS", None)
        if vals:
            out += ["", "Validations (`make validate`; one by name: `sphsim validate NAME`): "
                    + ", ".join(f"`{v}`" for v in vals)]
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------------------
# recorded results: validation/report.md and benchmarks/results/latest.json


def _recorded(path: Path) -> str:
    """When ``path`` was written: its last commit's date if the file is committed and
    unchanged, else its modification time (both UTC)."""
    try:
        dirty = subprocess.run(["git", "status", "--porcelain", "--", str(path)], cwd=ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        if not dirty:
            d = subprocess.run(["git", "log", "-1", "--format=%cI", "--", str(path)],
                               cwd=ROOT, capture_output=True, text=True,
                               timeout=10).stdout.strip()
            if d:
                t = datetime.datetime.fromisoformat(d).astimezone(datetime.timezone.utc)
                return t.strftime("%Y-%m-%d %H:%M UTC") + " (the commit that recorded it)"
    except (OSError, subprocess.SubprocessError):
        pass
    t = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.timezone.utc)
    return t.strftime("%Y-%m-%d %H:%M UTC") + " (the file's modification time)"


REPORT = ROOT / "validation" / "report.md"
BENCH = ROOT / "benchmarks" / "results" / "latest.json"
FIGURES = "validation-figures"   # where the report's figures land in the site


def _report_figures() -> list[str]:
    if not REPORT.exists():
        return []
    return list(dict.fromkeys(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", REPORT.read_text())))


def validation_markdown() -> str:
    if not REPORT.exists():
        return ("No validation report is stored in this checkout: `make validate` writes "
                "`validation/report.md`, and the next `make docs` shows it here.")
    text = REPORT.read_text()
    machine = re.search(r"^(?:\*\*)?[Mm]achine:?(?:\*\*)?:?\s*(.+)$", text, re.M)
    out = ["Command: `make validate` (that is, `sphsim validate all --out validation`), "
           "which writes `validation/report.md`; this page is built from that file.", "",
           f"Recorded: {_recorded(REPORT)}.", "",
           "Machine: " + (machine.group(1).strip() if machine else
                          "not recorded in the report; `make validate` runs on the machine "
                          "that calls it, and a row's wall time and particle-steps per second "
                          "are that machine's.") , ""]
    body = text.split("\n", 1)[1] if text.startswith("# ") else text
    # headings one level down (the page has its own title); figures into the site
    body = re.sub(r"^(#{2,5}) ", lambda m: "#" + m.group(1) + " ", body, flags=re.M)
    body = re.sub(r"!\[([^\]]*)\]\(([^)]+\.png)\)",
                  lambda m: f"![{m.group(1)}]({FIGURES}/{m.group(2)})", body)
    return "\n".join(out) + "\n" + body


def _fmt(v, spec):
    return "—" if v is None else format(v, spec)


def _per_particle(r: dict) -> str:
    """Peak memory above the interpreter's, per particle; "—" where the record cannot give it
    (a child's ru_maxrss that carried its parent's peak over the exec reads as no growth)."""
    b = (r["rss"] - r["base"]) / r["n"]
    return f"{b:.0f}" if b > 0 else "—"


def performance_markdown() -> str:
    if not BENCH.exists():
        return ("No benchmark record is stored in this checkout: `make bench` writes "
                "`benchmarks/results/latest.json`, and the next `make docs` shows it here.")
    rec = json.loads(BENCH.read_text())
    m = rec.get("machine", {})
    la0 = rec.get("load_average_before") or [None]
    la1 = rec.get("load_average_after") or [None]
    cmd = rec.get("command", "?")
    out = [f"Command: `{cmd}`" + (" (`make bench`)" if cmd == "python benchmarks/run.py" else "")
           + "; this page is built from the record it wrote, "
           "`benchmarks/results/latest.json`.",
           "",
           f"Recorded: {rec.get('started_utc', '?')} to {rec.get('finished_utc', '?')}, "
           f"commit {m.get('commit', '?')}.", "",
           f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, "
           f"{m.get('memory_gib', '?')} GiB; {m.get('os', '')}; Python {m.get('python', '?')}, "
           f"Numba {m.get('numba', '?')}, vectors {m.get('vectors', '?')}. "
           f"Load average (1 min) {_fmt(la0[0], '.1f')} before the run, {_fmt(la1[0], '.1f')} "
           "after it: a load well above 0 before the run means other work shared the cores, "
           "and every rate below is lower for it.",
           ""]
    b = rec.get("benchmarks", {})
    solver = (b.get("bench_solver") or {}).get("result")
    if solver:
        out += ["### The full step (`benchmarks/bench_solver.py`)", "",
                "Particle-steps per second = particles (fluid + wall) × steps / seconds of "
                "stepping, the median of the timed blocks; set-up and compilation apart. "
                "`auto:N` is the thread tuner that `sphsim run` uses, ending on N threads.", "",
                "| case | dim | particles | steps | step s | setup s | M particle-steps/s "
                "| M pairs/s | B/particle | threads | spread |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in solver:
            spread = "—" if r.get("spread") is None else f"{100 * r['spread']:.0f} %"
            out.append(f"| {r['case']} | {r['dim']} | {r['n']:,} | {r['steps']} | {r['secs']:.2f} | "
                       f"{r['setup']:.1f} | {r['pss'] / 1e6:.3f} | {r['pairs'] / 1e6:.1f} | "
                       f"{_per_particle(r)} | {r['threads']} | {spread} |")
        out.append("")
    prof = (b.get("bench_profile") or {}).get("result")
    if prof:
        total = sum(prof.values())
        out += ["### The cavity step, part by part (`benchmarks/bench_profile.py`)", "",
                "| part | seconds | share |", "|---|---|---|"]
        for k, v in sorted(prof.items(), key=lambda kv: -kv[1]):
            out.append(f"| {k} | {v:.3f} | {100 * v / total:.1f} % |")
        out.append("")
    thr = (b.get("bench_threads") or {}).get("result")
    if isinstance(thr, dict) and thr.get("rows"):
        lab = thr["labels"]
        out += [f"### {thr['compare'].capitalize()}, alternated in one process "
                "(`benchmarks/bench_threads.py`)", "",
                "Blocks of steps alternate between the two settings; each adjacent pair "
                "gives a ratio, so the host's drift cancels within it. Median ratio, "
                "quartiles, range; M particle-steps/s, the median block of each setting."
                + ("" if thr.get("stolen_s") is None else
                   f" CPU time the hypervisor took meanwhile: {thr['stolen_s']:.1f} s of "
                   f"{thr.get('seconds', 0):.0f} s."), "",
                f"| case | particles | {lab[2]} | quartiles | range | {lab[0]} M | {lab[1]} M |",
                "|---|---|---|---|---|---|---|"]
        for r in thr["rows"]:
            out.append(f"| {r['kind']} | {r['n']:,} | {r['median']:.2f} × | {r['q1']:.2f}–"
                       f"{r['q3']:.2f} | {r['lo']:.2f}–{r['hi']:.2f} | {r['m1']:.3f} | "
                       f"{r['m2']:.3f} |")
        out.append("")
    mach = ((b.get("bench_machine") or {}).get("result") or {}).get("rows")
    if mach:
        out += ["### What one core does (`benchmarks/bench_machine.py`)", "",
                "The limits a sweep's pair rate is read against (the module says what each "
                "loop measures); best of the repetitions.", "",
                "| figure | value | unit | |", "|---|---|---|---|"]
        for r in mach:
            out.append(f"| {r['figure']} | {r['value']:.3g} | {r['unit']} | {r['note']} |")
        out.append("")
    ops = (b.get("bench_operators") or {}).get("result")
    if ops:
        out += ["### Neighbour search and one G^k sweep (`benchmarks/bench_operators.py`)", "",
                "2D periodic lattice, h = 1.5 dx, Wendland C2, best of the repetitions.", "",
                "| particles | threads | search s | G^k s | pairs/s | B/particle (list) |",
                "|---|---|---|---|---|---|"]
        for r in ops:
            out.append(f"| {r['n']:,} | {r['threads']} | {r['search_s']:.4f} | "
                       f"{r['sweep_s']:.4f} | {r['n_pairs'] / r['sweep_s']:.3g} | "
                       f"{r['bytes_per_particle']:.0f} ({r['nl_bytes_per_particle']:.0f}) |")
        out.append("")
    out += _roofline(b)
    out += _peer_markdown()
    rest = [f"`{k}` {v.get('seconds', '?')} s" + ("" if v.get("ok", True) else
                                                 f" (failed: {v.get('error')})")
            for k, v in b.items()]
    out += ["Every benchmark of the run and its time: " + ", ".join(rest) + "."]
    return "\n".join(out)


# The work of one listed neighbour entry in the cavity's two sweeps, counted from the pair
# terms (sphsim.forces, sphsim.pairs) in the cavity's default configuration (2D, k = 1,
# central viscous term, transport stress, G{1} for shifting): the force sweep's entry takes
# about 52 flops, one square root and one division, and loads 12 numbers of b; the density
# sweep's about 21 flops and one square root, and loads 5. Per entry of either sweep, on
# average:
ENTRY_FLOPS, ENTRY_LOADS, ENTRY_SQRT_DIV = 37.0, 8.5, 0.75


def _roofline(b: dict) -> list[str]:
    """The cavity step against this machine's limits, from the record's bench_solver,
    bench_profile and bench_machine results."""
    mach = {r["figure"]: r["value"] for r in
            ((b.get("bench_machine") or {}).get("result") or {}).get("rows", [])}
    rows = [r for r in (b.get("bench_solver") or {}).get("result") or []
            if r["case"] == "cavity" and r["threads"] == 1]
    prof = (b.get("bench_profile") or {}).get("result") or {}
    if not (mach and rows and prof):
        return []
    r = max(rows, key=lambda r: r["n"] if r["n"] < 20000 else 0)   # nx = 100
    nf = r.get("n_fluid", r["n"])
    entries = 2 * r["listed"] * nf / r["n"]             # listed entries a particle-step
    step_ns = 1e9 / r["pss"]
    share = sum(v for k, v in prof.items() if "sweep" in k) / sum(prof.values())
    per = step_ns * share / entries                      # ns an entry, in the sweeps
    ghz = 4.0 / mach["add latency"]
    flop = ENTRY_FLOPS / mach["vector flop/s"]
    root = ENTRY_SQRT_DIV * mach["sqrt + div"]
    loads = ENTRY_LOADS * mach.get("gather 16 KiB scalar", mach.get("gather 16 KiB", 0.0))
    return ["### The step against the machine's limits", "",
            f"The cavity at nx = 100 ({r['n']:,} particles, {r['listed']:.1f} listed neighbour "
            f"entries a particle, the skin's included), one thread: {r['pss'] / 1e6:.3f} M "
            f"particle-steps/s, so {step_ns:.0f} ns a particle-step, of which the two sweeps "
            f"take {100 * share:.0f} % (the profile above): **{per:.1f} ns a listed entry, "
            f"about {per * ghz:.0f} cycles** at the {ghz:.2f} GHz the addition chain ran at. "
            "What an entry needs, at this core's measured rates:", "",
            "| resource | per entry | at this core's rate |", "|---|---|---|",
            f"| arithmetic | about {ENTRY_FLOPS:.0f} flops | {flop:.1f} ns at "
            f"{mach['vector flop/s']:.1f} Gflop/s |",
            f"| square root and division | {ENTRY_SQRT_DIV:g} of `1/sqrt` | {root:.1f} ns |",
            f"| loads of the neighbour's fields | about {ENTRY_LOADS:g} | {loads:.1f} ns at the "
            "random-gather rate within L1 |",
            f"| memory | under 10 bytes (the list and the fields stream through once a sweep) "
            f"| {10 / mach['triad']:.1f} ns at {mach['triad']:.1f} GB/s |", "",
            f"Added up, these come to {flop + root + loads:.1f} ns, and an entry takes "
            f"{per / (flop + root + loads):.1f} × that; the largest part is "
            + max([(flop, "the arithmetic"), (root, "the square root and division"),
                   (loads, "the loads of the neighbour's fields")])[1]
            + (". The sweeps run well above the sum of the limits: the latency of each "
               "entry's dependent chain (index, position, distance, square root, kernel "
               "polynomial, products, sums) is not hidden." if per > 2 * (flop + root + loads)
               else ": the sweeps run near what this core allows."), ""]


def _spread(values: list[float]) -> str:
    """``median [min–max]`` of the repetitions of one row."""
    v = sorted(values)
    return f"{statistics.median(v):.3f} [{v[0]:.3f}–{v[-1]:.3f}]"


def _peer_markdown() -> list[str]:
    """The side-by-side records, ``benchmarks/results/vs_*.json`` (``make bench-pysph``):
    each its own table with its command, date and machine."""
    out = []
    path = BENCH.parent / "vs_pysph.json"
    if path.exists():
        rec = json.loads(path.read_text())
        rows = rec["benchmarks"]["vs_pysph"]["result"]
        out += ["### sphsim against PySPH 1.0b2 (`benchmarks/vs_pysph.py`, `make bench-pysph`)",
                "", _record_line(rec) + " The lid-driven cavity at Re = 100, the same particles (fluid + wall) and "
                "steps (sphsim: Wendland C2 at h = 1.5 dx, Adami walls, the support 3 dx of "
                "PySPH's quintic spline at h = dx); median [min–max] of the alternated runs, "
                "M particle-steps/s.", "",
                "| nx | threads | particles sphsim / PySPH | sphsim | PySPH | sphsim / PySPH |",
                "|---|---|---|---|---|---|"]
        for r in rows:
            s, p = (_spread(r[k]) for k in ("sphsim_mpss", "pysph_mpss"))
            out.append(f"| {r['nx']} | {r['threads']} | {r['particles'][0]:,} / "
                       f"{r['particles'][1]:,} | {s} | {p} | {r['ratio']:.2f} |")
        out.append("")
    path = BENCH.parent / "vs_splishsplash.json"
    if path.exists():
        rec = json.loads(path.read_text())
        res = rec["benchmarks"]["vs_splishsplash"]["result"]
        out += ["### sphsim against SPlisHSPlasH 2.19 (`benchmarks/vs_splishsplash.py`, "
                "`make bench-splash`)", "",
                _record_line(rec) + f" The 3D dam break at nx = {res['nx']}, the same fluid "
                "particles; each program with its own boundary (SPlisHSPlasH: one layer of "
                "Akinci boundary particles; sphsim: its wall layers), kernel (cubic spline, "
                "support 2 dx; Wendland C2, support 3 dx) and time step (SPlisHSPlasH: the "
                "largest stable fixed step, bisected; sphsim: its automatic one); "
                f"{res['warmup']:g} s simulated to warm up, then {res['measure']:g} s timed; "
                "medians of the alternated runs. Pairs: a fluid particle's neighbours inside "
                "the support × fluid particles × steps / s.", "",
                "| program | threads | fluid / boundary | neighbours | δt s | M fluid "
                "particle-steps/s | M pairs/s | wall s per simulated s |",
                "|---|---|---|---|---|---|---|---|"]
        for r in res["timing"]:
            out.append(f"| {r['program']} | {r['threads']} | {r['n_fluid']:,} / "
                       f"{r['n_boundary']:,} | {r['neighbours']:.1f} | {r['dt']:.2e} | "
                       f"{r['psteps'] / 1e6:.3f} | {r['pairs'] / 1e6:.2f} | "
                       f"{r['wall_per_sim']:.0f} |")
        out.append("")
    path = BENCH.parent / "vs_pysph_time_to_solution.json"
    if path.exists():
        rec = json.loads(path.read_text())
        res = rec["benchmarks"]["vs_pysph_time_to_solution"]["result"]
        out += ["### Time to the same answer, sphsim and PySPH 1.0b2 "
                "(`benchmarks/vs_pysph_time_to_solution.py`, `make bench-pysph`)", "",
                _record_line(rec) + " The cavity at Re = 100 to t = 10, each program at its "
                "own resolutions; the error is sphsim's primary score (the fluid particles "
                "against the converged solution, the larger of the u and v RMS, units of U) "
                "for both; seconds from the start of the run's process to its end. At each "
                "PySPH run's error, sphsim's time is interpolated between its two runs that "
                "bracket it (its coarsest run's time where PySPH's error is above it).", "",
                "| threads | PySPH nx | error | PySPH s | sphsim s | PySPH / sphsim |",
                "|---|---|---|---|---|---|"]
        for r in res["summary"]:
            got = r["sphsim_s"] is not None
            out.append(f"| {r['threads']} | {r['pysph_nx']} | {r['error']:.4f} | "
                       f"{r['pysph_s']:.0f} | " + (f"{r['sphsim_s']:.0f} | {r['ratio']:.1f} |"
                                                  if got else "not reached | — |"))
        out += ["", "The runs:", "", "| program | nx | threads | t | error u / v | s |",
                "|---|---|---|---|---|---|"]
        for r in res["runs"]:
            out.append(f"| {r['program']} | {r['nx']} | {r['threads']} | {r['t_end']:.1f} | "
                       f"{r['rms_u']:.4f} / {r['rms_v']:.4f} | {r['secs']:.0f} |")
        out.append("")
    return out


def _record_line(rec: dict) -> str:
    m = rec.get("machine", {})
    return (f"Command: `{rec.get('command')}`. Recorded {rec.get('started_utc')} to "
            f"{rec.get('finished_utc')}, commit {m.get('commit', '?')}, on "
            f"{m.get('cpu', '?')} ({m.get('cores', '?')} cores), load average "
            f"{_fmt((rec.get('load_average_before') or [None])[0], '.1f')} before.")


GENERATORS = {"cli": cli_markdown, "cases": cases_markdown,
              "validation": validation_markdown, "performance": performance_markdown}


# --------------------------------------------------------------------------------------
# the hooks


def on_config(config, **kwargs):
    src = str(ROOT / "src")
    if src not in sys.path:
        sys.path.insert(0, src)   # document this tree, not an installed copy
    return config


def on_files(files, config, **kwargs):
    """The report's figures, copied into the site beside the validation page."""
    from mkdocs.structure.files import File
    for rel in _report_figures():
        src = ROOT / "validation" / rel
        if src.exists():
            files.append(File.generated(config, f"{FIGURES}/{rel}", abs_src_path=str(src)))
        else:
            log.warning("sphsim docs: validation/report.md shows %s, which is not stored", rel)
    return files


def on_page_markdown(markdown, page, config, files, **kwargs):
    def gen(m):
        name = m.group(1)
        if name not in GENERATORS:
            log.warning("sphsim docs: %s asks for an unknown generated block '%s'",
                        page.file.src_uri, name)
            return m.group(0)
        return GENERATORS[name]()
    return MARKER.sub(gen, markdown)


def on_page_content(html, page, config, files, **kwargs):
    """In the reference pages (generated from the code), '§N' (and the docstrings'
    'equations.md §N') link to that section of the method."""
    if not page.file.src_uri.startswith("reference/"):
        return html
    depth = page.file.src_uri.count("/")
    target = "../" * depth + "method.html"

    def link(m):
        sec = m.group(1)
        return f'<a href="{target}#s{sec.replace(".", "-")}">§{sec}</a>'
    html = re.sub(r"\(equations\.md\)", "(the method)", html)
    html = re.sub(r"equations\.md(?= §)", "the method,", html)
    # only in text, not inside tags
    parts = re.split(r"(<[^>]+>)", html)
    return "".join(p if p.startswith("<") else re.sub(r"§(\d(?:\.\d)?)", link, p)
                   for p in parts)
