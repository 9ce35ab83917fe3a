"""Command line: ``sphsim cases | run CASE | check CASE | resume DIR | validate CASE |
info DIR | render DIR | demo`` — a thin layer over :mod:`sphsim.runner` and :mod:`sphsim.io`.

CASE is a built-in case's name, a name an installed package registers, or a path to a
``.toml`` case file or a ``.py`` case module (:func:`sphsim.case.find`).

Exit codes: 0 done; 2 bad input (unknown case or parameter, wrong type, non-physical value,
unreadable config, an output directory that already holds a result, a missing or damaged
checkpoint) — one line on stderr, nothing on disk touched; 3 the run blew up (NaN, density
deviation, a leak: the last good state is kept as the last frame and the checkpoint);
130 interrupted by SIGINT (frames and a checkpoint written; ``sphsim resume`` continues).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from . import __version__
from . import cases as _cases
from .config import ConfigError, parse_assignments

EXIT_USAGE = 2
EXIT_BLOWUP = 3


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise ConfigError(message)


def _cmd_cases(args) -> int:
    for name in _cases.names():
        print(f"{name:<14} {_cases.get(name).description}")
    return 0


def _case_help(name: str) -> int:
    case = _cases.get(name)
    print(f"sphsim run {name} [--nx N] [--t-end T] [--steps S] [--set key=value ...] "
          f"[--config FILE.toml] --out DIR [--overwrite]")
    print(f"\n{case.description}\n\nparameters (name, default, unit, meaning):")
    for p in case.params:
        print("  " + p.help_line())
    return 0


def _overrides(args) -> dict:
    overrides = parse_assignments(args.set)
    if args.nx is not None:
        overrides["nx"] = args.nx
    if getattr(args, "force", False):
        overrides["accept_unstable_dt"] = "true"
    return overrides


def _cmd_check(args) -> int:
    """What ``run`` would build, without running: counts, dx, h, c0, δt and its limit."""
    from .runner import check_case
    for line in check_case(args.case, config_file=args.config, overrides=_overrides(args)):
        print(line)
    return 0


def _driver():
    """The runner module's run_case / resume_case, or the distributed driver's when this
    process is one of several MPI ranks (:mod:`sphsim.parallel`)."""
    from . import parallel
    if parallel.world() is not None:
        from .parallel import driver
        return driver
    from . import runner
    return runner


def _cmd_run(args) -> int:
    run_case = _driver().run_case
    if args.help:
        return _case_help(args.case)
    if args.out is None:
        raise ConfigError("--out DIR is required")
    sim = run_case(args.case, args.out, config_file=args.config, overrides=_overrides(args),
                   steps=args.steps, t_end=args.t_end, overwrite=args.overwrite,
                   progress=not args.quiet, **_run_control(args))
    return _exit_code(sim)


def _run_control(args) -> dict:
    if args.checkpoint_every is not None and args.checkpoint_every < 1:
        raise ConfigError("--checkpoint-every must be ≥ 1 step")
    if args.checkpoint_seconds is not None and not args.checkpoint_seconds > 0:
        raise ConfigError("--checkpoint-seconds must be > 0")
    if args.max_density_deviation is not None and not 0 < args.max_density_deviation < 1:
        raise ConfigError("--max-density-deviation must lie in (0, 1)")
    threads = args.threads
    if threads != "auto":
        try:
            threads = int(threads)
        except ValueError:
            threads = 0
        if threads < 1:
            raise ConfigError(f"--threads must be 'auto' or a positive integer, got "
                              f"{args.threads!r}")
    return {"checkpoint_every": args.checkpoint_every,
            "checkpoint_seconds": args.checkpoint_seconds, "on_blowup": args.on_blowup,
            "max_density_deviation": args.max_density_deviation, "threads": threads,
            "device": args.device, "precision": args.precision, "sweep": args.sweep}


def _exit_code(sim) -> int:
    from .parallel import is_root
    r = sim.stop_reason or ""
    if not is_root():   # (under MPI, rank 0 alone reports how the run ended)
        return 130 if r == "interrupted" else EXIT_BLOWUP if r.startswith("blow-up") else 0
    if r == "interrupted":
        print("sphsim: interrupted: frames so far and a checkpoint are written; continue with "
              "'sphsim resume DIR'", file=sys.stderr)
        return 130
    if r.startswith("blow-up"):
        print(f"sphsim: error: {r}; the last good state is the last frame and the checkpoint",
              file=sys.stderr)
        return EXIT_BLOWUP
    return 0


def _cmd_resume(args) -> int:
    resume_case = _driver().resume_case
    if args.steps is not None and args.t_end is not None:
        raise ConfigError("give --t-end or --steps, not both")
    sim = resume_case(args.dir, steps=args.steps, t_end=args.t_end, progress=not args.quiet,
                      **_run_control(args))
    return _exit_code(sim)


def _cmd_validate(args) -> int:
    """Run a case and compare it with its reference (the case's ``validate``); or run the
    named validation runs of the report (``all``, or a row name)."""
    from .runner import run_case
    from .validation import run_all, stopped_early, validations
    from . import parallel
    if parallel.world() is not None:
        raise ConfigError("'sphsim validate' runs in one process; under MPI, 'sphsim run' the "
                          "case, then score it in one process")
    if args.device not in (None, "cpu") and args.case == "all":
        raise ConfigError("--device cuda validates one case at a time: 'sphsim validate CASE "
                          "--device cuda'")
    if args.case == "all":
        _, done = run_all(args.out or "validation",
                          names=args.only.split(",") if args.only else None,
                          files=args.with_files, reuse=args.reuse)
        return _validation_exit(done, stopped_early)
    rows = validations()
    if args.case in rows and args.case not in _cases.names():
        _, done = run_all(args.out or f"out/{args.case}", names=[args.case], reuse=args.reuse)
        return _validation_exit(done, stopped_early)
    if args.reuse:
        raise ConfigError("--reuse goes with 'all' or a validation of the report by name")
    case = _cases.get(args.case)
    if not case.has_reference:
        raise ConfigError(f"case '{case.name}' has no reference to validate against "
                          f"(cases with one: {', '.join(n for n in _cases.names() if _cases.get(n).has_reference)})")
    overrides = _overrides(args)
    if args.re is not None:
        overrides["re"] = args.re
    out = args.out or f"out/{case.name}" + (f"_re{int(args.re)}" if args.re else "")
    sim = run_case(case, out, config_file=args.config, overrides=overrides,
                   steps=args.steps, t_end=args.t_end, overwrite=args.overwrite,
                   progress=not args.quiet, **_run_control(args))
    code = _exit_code(sim)
    if code != 0:
        return code        # a run that blew up or was interrupted validates nothing
    for row in case.validate(out, stream=sys.stdout):
        print(f"  {row['validation']}: {row['metric']}: {row['value']} (target "
              f"{row['target']}) {'PASS' if row['pass'] else 'MISS'}")
    print(f"  wall time {sim.wall_time_stepping:.1f} s stepping, "
          f"{sim.particle_steps_per_second / 1e6:.2f} M particle-steps/s, "
          f"{sim.state.step} steps, stopped: {sim.stop_reason}")
    return 0


def _validation_exit(rows, stopped_early) -> int:
    """Exit 3 when a validation run stopped before its end (its rows are misses)."""
    early = sorted({r["name"] for r in rows if stopped_early(r.get("stopped"))})
    if early:
        print(f"sphsim: error: validation runs stopped before their end: {', '.join(early)}",
              file=sys.stderr)
        return EXIT_BLOWUP
    return 0


def _cmd_info(args) -> int:
    from .io import open_result
    r = open_result(args.dir)
    a = r.attrs
    cfg = a.get("config", {})
    print(f"case: {a.get('case')}  dim: {a.get('dim')}  dx: {a.get('dx'):.5g}  h: {a.get('h'):.5g}")
    keys = ", ".join(f"{k}={cfg[k]}" for k in list(cfg)[:12])
    print(f"config: {keys}{' ...' if len(cfg) > 12 else ''}")
    if r.n_frames:
        f = r.frame(-1)
        nf = int(np.count_nonzero(f["kind"] == 0))
        print(f"particles: {len(f['kind'])} ({nf} fluid)")
        print(f"frames: {r.n_frames}, t = {r.times[0]:.4g} … {r.times[-1]:.4g}, "
              f"last step {r.steps[-1]}")
    print(f"complete: {'yes' if r.complete else 'no'}")
    from .io import OutputError, read_checkpoint
    try:
        st, meta, _ = read_checkpoint(args.dir)
        print(f"resumable: yes, from step {st.step} (t = {st.time:.6g})")
    except OutputError as e:
        print(f"resumable: no ({e})")
    return 0


def _cmd_render(args) -> int:
    """An animation and a PNG of chosen frames of a result (:mod:`sphsim.render`)."""
    from .render import run_from_args
    return run_from_args(args)


def _cmd_demo(args) -> int:
    """A small operator demonstration: gradients of a smooth field on a periodic lattice."""
    from . import operators as op
    from .cases import lattice
    print("sphsim operator demo: A = sin(2πx) cos(2πy) on periodic lattices, h = 1.5 dx, "
          "Wendland C2")
    print(f"{'nx':>5} {'N':>7} {'|G-∇A|max':>11} {'|G^k-∇A|':>11} {'|G~^k-∇A|':>11} "
          f"{'|J^γ{1}-1|':>11}")
    for nx in (16, 32, 64):
        dx = 1.0 / nx
        x = lattice([0, 0], [1, 1], dx)
        n = len(x)
        m = np.full(n, dx * dx)
        rho = np.ones(n)
        A = np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])
        gx = 2 * np.pi * np.cos(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])
        gy = -2 * np.pi * np.sin(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1])
        ex = np.stack([gx, gy], 1)
        h = 1.5 * dx
        errs = [np.abs(f(x, m, rho, A, h, box=[1, 1]) - ex).max() / (2 * np.pi)
                for f in (op.G, op.G_k, op.G_k_tilde)]
        j = np.abs(op.J_gamma(x, m, rho, np.ones(n), h, box=[1, 1]) - 1).max()
        print(f"{nx:>5} {n:>7} {errs[0]:>11.3e} {errs[1]:>11.3e} {errs[2]:>11.3e} {j:>11.1e}")
    print("(errors relative to max|∇A| = 2π; they fall as dx² at fixed h/dx)")
    return 0


def _add_run_control(p):
    p.add_argument("--checkpoint-every", type=int, metavar="STEPS",
                   help="also write DIR/checkpoint.h5 every STEPS steps")
    p.add_argument("--checkpoint-seconds", type=float, default=600.0, metavar="S",
                   help="write DIR/checkpoint.h5 every S seconds of wall time (and always "
                        "at the end; default 600)")
    p.add_argument("--on-blowup", choices=("stop", "warn"), default="stop",
                   help="on NaN/Inf, a density deviation or a leak: stop (exit 3) or warn "
                        "and go on (NaN/Inf stops either way)")
    p.add_argument("--max-density-deviation", type=float, default=None, metavar="F",
                   help="blow-up when |rho/rho0 - 1| exceeds F (default: the case's, "
                        "0.10 unless its file sets run.max_density_deviation)")
    p.add_argument("--threads", default="auto", metavar="N|auto",
                   help="threads to step with; auto (default): the faster of 1 and all "
                        "cores, measured as the run goes")
    # a CUDA device (sphsim.gpu, the optional extra sphsim[gpu]); float32: device storage
    p.add_argument("--device", choices=("cpu", "cuda"), default=None,
                   help="step on the CPU or a CUDA GPU (the gpu extra; docs/gpu.md); default: "
                        "the case's, cpu unless its file sets run.device")
    p.add_argument("--sweep", choices=("auto", "pair_once", "gather"), default="auto",
                   help="pair traversal of the sweeps: pair_once (each pair once) or "
                        "gather (each particle over all its neighbours, as under mpiexec); "
                        "auto (default): pair_once in 3D, gather in 2D; equal at round-off")
    p.add_argument("--precision", choices=("float64", "float32"), default=None,
                   help="with --device cuda: float32 storage of the gathered arrays, "
                        "float64 sums (default: the case's, float64)")


def _add_case_args(p):
    """The options shared by ``run`` and ``validate``."""
    p.add_argument("--nx", type=int,
                   help="fluid particles across the case's reference length (parameter nx)")
    p.add_argument("--t-end", type=float, dest="t_end",
                   help="simulated end time in seconds, from the run's start")
    p.add_argument("--steps", type=int, help="stop after this many steps from the run's start")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="set a parameter (a case file's: section.key=value); repeatable")
    p.add_argument("--config", metavar="FILE.toml",
                   help="a flat TOML table of case parameters (applied before --set)")
    p.add_argument("--out", metavar="DIR", help="the output directory")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a result already in --out (otherwise refused, exit 2)")
    p.add_argument("--quiet", action="store_true",
                   help="no derived-parameter header, no progress lines")
    p.add_argument("--force", action="store_true",
                   help="accept a fixed dt above the stability limit")
    _add_run_control(p)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sphsim", description="Weakly compressible SPH, validated.")
    p.add_argument("--version", action="version", version=f"sphsim {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    sub.add_parser("cases", help="list the cases, one line each")
    r = sub.add_parser("run", help="run a case", add_help=False)
    r.add_argument("case", help="a case name (sphsim cases), a .toml case file or a .py case "
                               "module")
    r.add_argument("-h", "--help", action="store_true", help="this case's parameters")
    _add_case_args(r)
    rs = sub.add_parser("resume", help="continue a run from its checkpoint")
    rs.add_argument("dir", help="a result directory with a checkpoint.h5")
    rs.add_argument("--t-end", type=float, dest="t_end",
                    help="a new end time (default: the run's own)")
    rs.add_argument("--steps", type=int, help="a new step limit, from the run's start")
    rs.add_argument("--quiet", action="store_true", help="no progress lines")
    _add_run_control(rs)
    c = sub.add_parser("check", help="what a run would build, without running it")
    c.add_argument("case", help="a case name, a .toml case file or a .py case module")
    c.add_argument("--nx", type=int, help="fluid particles across the reference length")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="set a parameter (a case file's: section.key=value); repeatable")
    c.add_argument("--config", metavar="FILE.toml", help="a flat TOML table of parameters")
    c.add_argument("--force", action="store_true",
                   help="accept a fixed dt above the stability limit")
    v = sub.add_parser("validate", help="run a case and compare with its reference")
    v.add_argument("case", help="a case with a reference (a name, a .toml or .py file), "
                               "'all', or one validation of the report by name")
    v.add_argument("--re", type=float, help="cavity: the Reynolds number (100, 400, 1000)")
    v.add_argument("--only", metavar="NAMES", help="with 'all': comma-separated subset")
    v.add_argument("--with", dest="with_files", nargs="*", default=[], metavar="FILE",
                   help="with 'all': the validation runs of these case files too")
    v.add_argument("--reuse", action="store_true",
                   help="with 'all' or a report row: score a complete result already in "
                        "the output directory, made with the same parameters, instead of "
                        "running it again (the report marks it with its run's date)")
    _add_case_args(v)
    i = sub.add_parser("info", help="summarise a result directory")
    i.add_argument("dir", help="a result directory")
    sub.add_parser("demo", help="a small operator demonstration (prints a table)")
    from .render import add_parser as add_render_parser
    add_render_parser(sub)
    return p


def main(argv=None) -> int:
    from .io import OutputError
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        cmd = {"cases": _cmd_cases, "run": _cmd_run, "info": _cmd_info, "demo": _cmd_demo,
               "validate": _cmd_validate, "resume": _cmd_resume, "check": _cmd_check,
               "render": _cmd_render}
        return cmd[args.command](args)
    except (ConfigError, OutputError) as e:
        from .parallel import is_root
        if is_root():   # (under MPI every rank raises it alike: one line, from rank 0)
            print(f"sphsim: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sphsim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
