"""Command line: ``sphsim cases | run CASE | resume DIR | validate CASE | info DIR | demo``
— a thin layer over :mod:`sphsim.runner` and :mod:`sphsim.io`.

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
        print(f"{name:<14} {_cases.get(name).DESCRIPTION}")
    return 0


def _case_help(name: str) -> int:
    mod = _cases.get(name)
    print(f"sphsim run {name} [--nx N] [--t-end T] [--steps S] [--set key=value ...] "
          f"[--config FILE.toml] --out DIR [--overwrite]")
    print(f"\n{mod.DESCRIPTION}\n\nparameters (name, default, unit, meaning):")
    for p in mod.PARAMS:
        print("  " + p.help_line())
    return 0


def _cmd_run(args) -> int:
    from .runner import run_case
    if args.help:
        return _case_help(args.case)
    if args.out is None:
        raise ConfigError("--out DIR is required")
    overrides = parse_assignments(args.set)
    if args.nx is not None:
        overrides["nx"] = args.nx
    if args.force:
        overrides["force"] = "true"
    sim = run_case(args.case, args.out, config_file=args.config, overrides=overrides,
                   steps=args.steps, t_end=args.t_end, overwrite=args.overwrite,
                   progress=not args.quiet, **_run_control(args))
    return _exit_code(sim)


def _run_control(args) -> dict:
    if args.checkpoint_every is not None and args.checkpoint_every < 1:
        raise ConfigError("--checkpoint-every must be ≥ 1 step")
    if args.checkpoint_seconds is not None and not args.checkpoint_seconds > 0:
        raise ConfigError("--checkpoint-seconds must be > 0")
    if not 0 < args.max_density_deviation < 1:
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
            "device": args.device, "precision": args.precision}


def _exit_code(sim) -> int:
    r = sim.stop_reason or ""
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
    from .runner import resume_case
    if args.steps is not None and args.t_end is not None:
        raise ConfigError("give --t-end or --steps, not both")
    sim = resume_case(args.dir, steps=args.steps, t_end=args.t_end, progress=not args.quiet,
                      **_run_control(args))
    return _exit_code(sim)


def _cmd_validate(args) -> int:
    """Run a case and compare it with its published reference."""
    from .runner import run_case
    from .validation import VALIDATIONS, run_all
    if args.device != "cpu" and (args.case == "all" or args.case in VALIDATIONS and
                                 args.case not in ("cavity", "dam_break")):
        raise ConfigError("--device cuda: 'validate cavity' and 'validate dam_break' only")
    if args.case == "all":
        run_all(args.out or "validation", names=args.only.split(",") if args.only else None)
        return 0
    if args.case == "dam_break":
        from .cases import dam_break
        overrides = parse_assignments(args.set)
        if args.nx is not None:
            overrides["nx"] = args.nx
        out = args.out or "out/dam_break"
        sim = run_case("dam_break", out, config_file=args.config, overrides=overrides,
                       steps=args.steps, t_end=args.t_end, overwrite=args.overwrite,
                       progress=not args.quiet, **_run_control(args))
        dam_break.write_validation(out)
        return _exit_code(sim)
    if args.case in VALIDATIONS and args.case != "cavity":
        # a named validation of the report, at its stated resolution
        run_all(args.out or f"out/{args.case}", names=[args.case])
        return 0
    if args.case != "cavity":
        known = ", ".join(["cavity", "dam_break", "all", *VALIDATIONS])
        raise ConfigError(f"no validation named '{args.case}' (known: {known})")
    from .cases import cavity
    overrides = parse_assignments(args.set)
    overrides["re"] = args.re
    if args.nx is not None:
        overrides["nx"] = args.nx
    out = args.out or f"out/cavity_re{int(args.re)}"
    if int(args.re) not in (100, 400, 1000) or args.re != int(args.re):
        raise ConfigError("Ghia et al. (1982) tabulate Re = 100, 400 and 1000 only")
    sim = run_case("cavity", out, config_file=args.config, overrides=overrides,
                   steps=args.steps, t_end=args.t_end, overwrite=args.overwrite,
                   progress=not args.quiet, **_run_control(args))
    cavity.write_validation(out, re=args.re)
    print(f"  wall time {sim.wall_time_stepping:.1f} s stepping, "
          f"{sim.particle_steps_per_second / 1e6:.2f} M particle-steps/s, "
          f"{sim.state.step} steps, stopped: {sim.stop_reason}")
    return 130 if sim.stop_reason == "interrupted" else 0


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
    p.add_argument("--checkpoint-every", type=int, metavar="STEPS")
    p.add_argument("--checkpoint-seconds", type=float, default=600.0, metavar="S")
    p.add_argument("--on-blowup", choices=("stop", "warn"), default="stop")
    p.add_argument("--max-density-deviation", type=float, default=0.10, metavar="F",
                   help="blow-up when |rho/rho0 - 1| exceeds F (default 0.10)")
    p.add_argument("--threads", default="auto", metavar="N|auto",
                   help="threads to step with; auto (default): the faster of 1 and all "
                        "cores, measured as the run goes")
    # a CUDA device (sphsim.gpu, the optional extra sphsim[gpu]); float32: device storage
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--precision", choices=("float64", "float32"), default="float64")


def _add_case_args(p):
    """The options shared by ``run`` and ``validate``."""
    p.add_argument("--nx", type=int)
    p.add_argument("--t-end", type=float, dest="t_end")
    p.add_argument("--steps", type=int)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--quiet", action="store_true")
    _add_run_control(p)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="sphsim", description="Weakly compressible SPH, validated.")
    p.add_argument("--version", action="version", version=f"sphsim {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    sub.add_parser("cases", help="list the cases, one line each")
    r = sub.add_parser("run", help="run a case", add_help=False)
    r.add_argument("case")
    r.add_argument("-h", "--help", action="store_true", help="this case's parameters")
    _add_case_args(r)
    r.add_argument("--force", action="store_true",
                   help="accept a fixed dt above the stability limit")
    rs = sub.add_parser("resume", help="continue a run from its checkpoint")
    rs.add_argument("dir")
    rs.add_argument("--t-end", type=float, dest="t_end")
    rs.add_argument("--steps", type=int)
    rs.add_argument("--quiet", action="store_true")
    _add_run_control(rs)
    v = sub.add_parser("validate", help="run a case and compare with published data")
    v.add_argument("case")
    v.add_argument("--re", type=float, default=100.0)
    v.add_argument("--only", metavar="NAMES", help="with 'all': comma-separated subset")
    _add_case_args(v)
    i = sub.add_parser("info", help="summarise a result directory")
    i.add_argument("dir")
    sub.add_parser("demo", help="a small operator demonstration").add_argument("--out")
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
               "validate": _cmd_validate, "resume": _cmd_resume}
        return cmd[args.command](args)
    except (ConfigError, OutputError) as e:
        print(f"sphsim: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sphsim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
