"""The one driver that runs every case: configuration → setup → simulation → output.

:func:`run_case` is what ``sphsim run`` calls, and what a script calls for the same result
(see ``examples/``). It resolves the configuration (defaults → TOML file → ``key=value``),
builds the case, prints the derived parameters, writes ``DIR/result.h5`` (+ ``result.xdmf``)
on the case's output interval, prints progress, and returns the finished
:class:`~sphsim.simulation.Simulation`.
"""
from __future__ import annotations

import functools
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from . import __version__
from .case import Case, find
from .compilation import vector_setting
from .config import ConfigError, load_toml
from .io import OutputError, ResultWriter, read_checkpoint, write_checkpoint
from .monitors import MAX_DENSITY_DEVIATION, HealthCheck, LeakCheck
from .simulation import EverySteps, EveryWall, ProgressPrinter

__all__ = ["RunControl", "configure", "check_case", "run_case", "resume_case",
           "derived_lines", "run_record", "source_revision", "MAX_STEPS"]

# The result's index is rewritten at most this often (seconds of wall time) while a run
# writes frames, and before every checkpoint and at the end (ResultWriter's list_every):
# a rewrite costs O(frames), and after every frame it would be most of a small run's
# output time; a viewer following a run sees its frames at most this late.
LIST_EVERY_S = 1.0


@dataclass(kw_only=True)
class RunControl:
    """How a run is driven, beside its case: progress lines (every ``progress_seconds`` of
    wall time, on ``stream``), checkpoints (every ``checkpoint_every`` steps and/or
    ``checkpoint_seconds`` of wall time, and always at the end), the health check (every
    ``check_every`` steps; ``on_blowup`` "stop" or "warn"; the density deviation allowed),
    the thread count ("auto", or an int), the device ("cpu" or "cuda", with its
    ``precision``) and the sweep's pair traversal (:attr:`sphsim.model.WCSPH.sweep`;
    "auto": pair-once in 3D and the gather in 2D on one process, the gather under MPI)."""

    progress: bool = True
    progress_seconds: float = 5.0
    stream: Any = None
    checkpoint_every: int | None = None
    checkpoint_seconds: float | None = 600.0
    on_blowup: str = "stop"
    check_every: int = 1
    max_density_deviation: float | None = None   # None: the case's (Setup.density_bound)
    threads: Any = "auto"
    device: str | None = None       # None: the case's (Setup.device, "cpu" by default)
    precision: str | None = None    # None: the case's (Setup.precision)
    sweep: str = "auto"

    def resolve(self, setup) -> None:
        """Fill what the command line left to the case: its device and precision, checked
        (a missing device or driver is a ConfigError, before anything is written)."""
        self.device = self.device or setup.device
        self.precision = self.precision or (setup.precision if self.device == setup.device
                                            else "float64")
        _check_device(self.device, self.precision)


MAX_STEPS = 1e9   # years of stepping on this machine: a run asking for more is a mistake


def configure(case, *, config_file=None, overrides: dict | None = None,
              text: str | None = None) -> tuple:
    """(case, resolved config dict) for ``case`` — a :class:`~sphsim.case.Case` or what
    :func:`sphsim.case.find` takes (a name, or a path to a case file or module) — with the
    given layers: defaults → ``config_file`` (a flat TOML table) → ``overrides``."""
    mod = case if isinstance(case, Case) else find(case, text=text)
    layers = []
    if config_file is not None:
        layers.append(load_toml(config_file))
    if overrides:
        layers.append(overrides)
    return mod, mod.configure(*layers)


def derived_lines(setup, cfg) -> list[str]:
    """Human-readable derived parameters: dx, h, c0, δt and its limit, D, r0, counts."""
    m = setup.model
    st = setup.state
    lim = setup.derived.get("dt_limits", {})
    lims = ", ".join(f"{k} {v:.3g}" for k, v in lim.items() if v != float("inf"))
    lines = [
        f"particles: {st.n_fluid} fluid + {st.n - st.n_fluid} wall = {st.n}",
        f"dx = {m.dx:.5g}, h = {m.h:.5g} ({m.h / m.dx:g} dx), kernel {m.kernel.name}, "
        f"support {m.kernel.radius(m.h):.5g}",
        f"c0 = {m.eos.c0:g}, rho0 = {m.eos.rho0:g}, Tait xi = {m.eos.xi:g}, C = {m.eos.C:g} "
        f"(background pressure {m.eos.background:.4g}), nu = {m.nu:.4g}, k = {m.k:g}",
        f"dt = {setup.dt:.4g} ({setup.dt_limit}; limits: {lims})",
        f"walls: {m.wall.name}, spacing {m.wall_spacing:.4g}, LJ D = {m.lj_D:.4g}, "
        f"r0 = {m.lj_r0:.4g}; viscous scale {m.visc_scale:.4f}",
        f"vectors: {vector_setting()}",
    ]
    for key, (value, how) in setup.derived.get("auto", {}).items():
        lines.append(f"{key} = {value:.6g} (auto: {how})")
    if setup.motions:
        lines.append("moving solids: " + ", ".join(
            f"{mo.name} ({mo.kind}, {mo.law.name}, {mo.indices.size} particles)"
            for mo in setup.motions))
    if setup.probes:
        lines.append("probes: " + ", ".join(p.describe() for p in setup.probes))
    if setup.max_density_deviation != MAX_DENSITY_DEVIATION:
        lines.append(f"health: density deviation allowed {setup.max_density_deviation:g} "
                     f"(the case's; default {MAX_DENSITY_DEVIATION:g})")
    return lines


def check_case(case, *, config_file=None, overrides: dict | None = None) -> list[str]:
    """What ``run_case`` would build, as lines to print, without running: the particle
    counts, dx, h, c0, δt and its limit, the steps to the end, moving solids and probes."""
    mod, cfg = configure(case, config_file=config_file, overrides=overrides)
    setup = mod.build(cfg)
    _check_setup(setup, mod.name)
    steps = setup.t_end / setup.dt
    return ([f"case {mod.name}: {mod.description}"] + ["  " + s for s in derived_lines(setup, cfg)]
            + [f"  t_end = {setup.t_end:g} s: {steps:.4g} steps; output every "
               f"{setup.output_interval:g} s ({setup.t_end / setup.output_interval:.4g} "
               f"frames)" + ("" if setup.final_output is None else
                             f", every {setup.final_output[1]:g} s over the last "
                             f"{setup.final_output[0]:g} s")])


def _checkpoint_meta(case, cfg, setup_dt, t_end, steps):
    return {**case.checkpoint_meta(), "config": cfg, "dt": setup_dt, "t_end": t_end,
            "steps": steps, "sphsim_version": __version__, "vectors": vector_setting()}


def run_case(case, out_dir, *, config_file=None, overrides: dict | None = None,
             steps: int | None = None, t_end: float | None = None, overwrite: bool = False,
             **control):
    """Run ``case`` into ``out_dir``; returns the finished Simulation.

    ``t_end`` and ``steps`` override the case's end (both count from the run's start);
    ``control``: the fields of :class:`RunControl` (progress, checkpoints, health check,
    threads, device). Checkpoints (``DIR/checkpoint.h5``) are also written after SIGINT or a
    blow-up, from the last good state. Raises ConfigError / OutputError (one-line messages)
    on bad input, before anything is written.
    """
    started = time.perf_counter()
    ctl = RunControl(**control)
    mod, cfg = configure(case, config_file=config_file, overrides=overrides)
    if ctl.device is not None:
        _check_device(ctl.device, ctl.precision or "float64")
    _check_sweep(ctl.sweep)
    if t_end is not None:
        cfg = mod.with_end_time(cfg, _end_time(t_end))
    if steps is not None and steps < 0:
        raise ConfigError(f"--steps must be ≥ 0, got {steps}")
    setup = mod.build(cfg)
    _check_setup(setup, mod.name)
    ctl.resolve(setup)
    if ctl.device == "cuda" and _cpu_only(setup):
        raise ConfigError(f"{_cpu_only(setup)} runs on the CPU (--device cpu), not on a CUDA "
                          "device")
    planned = setup.t_end / setup.dt if steps is None else steps
    if planned > MAX_STEPS:
        raise ConfigError(f"this run would take {planned:.3g} steps (dt = {setup.dt:.3g} s, set "
                          f"by the {setup.dt_limit} limit, to t_end = {setup.t_end:g} s); "
                          f"more than {MAX_STEPS:.0e}: check the parameters, or give --steps")
    writer = ResultWriter(Path(out_dir), case=mod.name, dim=setup.state.dim,
                          dx=setup.model.dx, h=setup.model.h, config=_recorded(cfg, setup),
                          overwrite=overwrite, list_every=LIST_EVERY_S)
    meta = _checkpoint_meta(mod, cfg, setup.dt, setup.t_end, steps)
    return _drive(mod, cfg, setup, writer, meta, Path(out_dir), steps, ctl, fresh=True,
                  started=started)


def _recorded(cfg: dict, setup) -> dict:
    """The configuration a result records: ``cfg`` with each automatic default (a
    parameter left ``None``) replaced by the value derived for it."""
    out = dict(cfg)
    for key, (value, _) in setup.derived.get("auto", {}).items():
        if key in out and out[key] is None:
            out[key] = value
    return out


def _end_time(t_end) -> float:
    """--t-end as a float: positive and finite (ConfigError otherwise)."""
    t = float(t_end)
    if not (t > 0.0 and t < float("inf")):
        raise ConfigError(f"--t-end must be a positive, finite time, got {t_end!r}")
    return t


def _cpu_only(setup) -> str | None:
    """What of the set-up's model runs on the CPU, in one process, only (None: nothing)."""
    m = setup.model
    if getattr(m, "continuity", "k_family") == "renormalised":
        return "continuity 'renormalised'"
    if getattr(m, "normal_backstop_on", False):
        return "the normal backstop (backstop 'normal')"
    return None


def _check_setup(setup, case: str) -> None:
    """What a case's set-up must hold for its model to run (ConfigError otherwise)."""
    if not (setup.output_interval is not None and setup.output_interval > 0):
        raise ConfigError(f"case '{case}' sets no positive output interval")
    wall = setup.model.wall
    if wall.mirror and "wall_normal" not in setup.state.extra:
        raise ConfigError(f"wall model '{wall.name}' needs each wall particle's normal and "
                          f"depth, which case '{case}' does not provide; use wall=adami")


def resume_case(out_dir, *, steps: int | None = None, t_end: float | None = None,
                **control):
    """Continue the run in ``out_dir`` from its checkpoint, to ``t_end`` / ``steps`` (counted
    from the run's start; default: the run's own); ``control`` as for :func:`run_case`.
    Frames written after the checkpoint's step are dropped first, so the result is the one
    an uninterrupted run writes."""
    started = time.perf_counter()
    ctl = RunControl(**control)
    stream = ctl.stream
    out = Path(out_dir)
    if ctl.device is not None:
        _check_device(ctl.device, ctl.precision or "float64")
    _check_sweep(ctl.sweep)
    state, meta, _ = read_checkpoint(out)
    try:
        spec = str(meta["case"])
        text = meta.get("case_text")
        mod = find(spec, text=None if text is None else str(text))
        cfg = mod.restore(dict(meta["config"]))
        dt = float(meta["dt"])
    except ConfigError as e:
        raise OutputError(f"checkpoint in '{out}': its case cannot be set up again: {e}"
                          ) from None
    except (KeyError, TypeError, ValueError) as e:
        raise OutputError(f"checkpoint in '{out}' has damaged metadata ({e})") from None
    if not (dt > 0):
        raise OutputError(f"checkpoint in '{out}' has a non-positive time step")
    if t_end is not None:
        cfg = mod.with_end_time(cfg, _end_time(t_end))
    setup = mod.build(cfg)
    if state.n != setup.state.n or state.dim != setup.state.dim or \
            state.n_fluid != setup.state.n_fluid:
        raise OutputError(f"checkpoint in '{out}' does not match its case's particle set")
    for mo in setup.motions:    # a solid's reference positions are the set-up's, not the
        mo.bind(setup.state)    # checkpoint's (where it has moved)
    setup.state = state
    setup.dt = dt
    ctl.resolve(setup)
    if ctl.device == "cuda" and _cpu_only(setup):
        raise ConfigError(f"{_cpu_only(setup)} runs on the CPU (--device cpu), not on a CUDA "
                          "device")
    if steps is None and t_end is None:
        steps = meta.get("steps")   # the run's own end; an explicit --t-end replaces both
    by_steps = steps is not None and state.step >= steps
    if by_steps or state.time >= setup.t_end - 1e-9 * dt:
        end, hint = ((f"step {steps}", "more --steps, or a --t-end") if by_steps else
                     (f"t_end = {setup.t_end:g}", "a later --t-end"))
        print(f"sphsim: note: the run in {out} is already at step {state.step}, "
              f"t = {state.time:.6g}, past {end}: nothing to step (give {hint})",
              file=stream or sys.stderr)
    writer = ResultWriter.resume(out, list_every=LIST_EVERY_S)
    writer.truncate_after_step(state.step)
    was = str(meta.get("vectors", ""))
    meta = _checkpoint_meta(mod, cfg, dt, setup.t_end, steps)
    if ctl.progress:
        print(f"sphsim: resuming {mod.name} in {out} at step {state.step}, t = {state.time:.6g}",
              file=stream or sys.stderr)
    if was and was.split()[0] != meta["vectors"].split()[0]:
        # (sphsim.compilation: the sums' association depends on the vector width)
        print(f"sphsim: note: the run's sweeps were compiled with vectors {was}, this "
              f"resume's with {meta['vectors']}: it continues equal to round-off, not bit "
              "for bit", file=stream or sys.stderr)
    return _drive(mod, cfg, setup, writer, meta, out, steps, ctl, fresh=False,
                  started=started)


def run_record(sim, reason, started: float) -> dict:
    """How a run went, as its result records it (``Result.attrs["run"]``): why it stopped,
    its steps and particle-steps, the seconds from the command's start (set-up and
    compilation included) and those spent stepping, when it finished (UTC) and the source
    it ran from (:func:`source_revision`)."""
    return {"stop_reason": reason, "steps": int(sim.steps_taken),
            "particle_steps": int(sim.steps_taken) * int(sim.state.n),
            "elapsed_s": round(time.perf_counter() - started, 3),
            "stepping_s": round(float(sim.wall_time_stepping), 3),
            "particle_steps_per_second": float(sim.particle_steps_per_second),
            "finished": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "source": source_revision()}


@functools.lru_cache(maxsize=1)
def source_revision() -> str:
    """The version, and where the package is a git checkout its commit (with "+changes"
    when the package's tracked files differ from it; outputs written into the checkout,
    such as ``validation/``, do not count), so that a result says which code made it."""
    here = Path(__file__).resolve().parent
    try:
        git = ["git", "-C", str(here)]
        head = subprocess.run(git + ["rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return __version__
        dirty = subprocess.run(git + ["status", "--porcelain", "--untracked-files=no",
                                      "--", str(here)], capture_output=True, text=True,
                               timeout=10)
        return (f"{__version__} {head.stdout.strip()}"
                + ("+changes" if dirty.stdout.strip() else ""))
    except (OSError, subprocess.SubprocessError):
        return __version__


def _check_sweep(sweep):
    from .model import SWEEPS
    if sweep != "auto" and sweep not in SWEEPS:
        raise ConfigError(f"--sweep must be auto, {', '.join(SWEEPS)}; got {sweep!r}")


def _check_device(device, precision):
    if device != "cpu" or precision != "float64":   # (sphsim.gpu: an optional extra)
        from .gpu.drive import check_device
        check_device(device, precision)


def _drive(mod, cfg, setup, writer, meta, out, steps, ctl: RunControl, *, fresh: bool,
           started: float):
    """Step ``setup`` to its end with writers, checkpoints, probes, health and progress
    (``fresh``: a new run, not a resumed one; ``started``: its ``perf_counter`` at the
    command's start, for the elapsed time the result records)."""
    stream = ctl.stream or sys.stderr
    if ctl.progress and fresh:
        print(f"sphsim: case {meta['case']} -> {out}", file=stream)
        for line in derived_lines(setup, cfg):
            print("  " + line, file=stream)
    if ctl.device == "cuda":   # the same step on a CUDA device (sphsim.gpu.drive)
        from .gpu.drive import device_simulation
        sim, checker = device_simulation(setup, steps, ctl.precision)
    else:
        if ctl.sweep != "auto":
            setup.model.sweep = ctl.sweep
        sim, checker = setup.simulation(steps=steps, threads=ctl.threads), HealthCheck
    health = checker(rho0=setup.model.eos.rho0, domain=setup.domain, action=ctl.on_blowup,
                     stream=stream, max_density_deviation=setup.density_bound(ctl.max_density_deviation))
    health.start(sim.state)
    if setup.solids:   # before the health check: a stop then keeps the state before the leak
        sim.add_callback(LeakCheck(setup.solids, health),
                         EverySteps(max(ctl.check_every, 10)), "leak")
    sim.add_callback(health, EverySteps(ctl.check_every), "health")
    sim.add_writer(lambda s: writer.write_frame(s.state), setup.output_schedule())
    sim._last_written_step = writer.last_step  # a resumed run does not rewrite its frame
    probes = None
    if setup.probes:
        from .probes import ProbeSet
        probes = ProbeSet(setup.probes, out / "probes", model=setup.model,
                          resume_step=None if fresh else sim.state.step)
        probes.attach(sim)

    def checkpoint(s):
        s.integrator.sync(s.state)
        writer.sync()   # every frame before the checkpoint listed: a resume finds them
        write_checkpoint(out, s.state, meta=meta)

    if ctl.checkpoint_every:
        sim.add_callback(checkpoint, EverySteps(ctl.checkpoint_every), "checkpoint")
    if ctl.checkpoint_seconds:
        sim.add_callback(checkpoint, EveryWall(ctl.checkpoint_seconds), "checkpoint")
    if ctl.progress:
        sim.add_callback(ProgressPrinter(stream), EveryWall(ctl.progress_seconds), "progress")
    complete, reason = False, None
    try:
        reason = sim.run(final_write=False)
        if health.problem is not None and health.last_good is not None:
            # keep the last good state, not the broken one
            sim.state = health.last_good
            setup.state = health.last_good
            sim.integrator.sync(sim.state)
        last = writer.last_step
        if last is None or sim.state.step > last:
            sim.write_now()
        checkpoint(sim)
        complete = reason is not None and not reason.startswith(("blow-up", "interrupted"))
    finally:
        writer.close(complete=complete, run=run_record(sim, reason, started))
        if probes is not None:
            probes.close(sim)
    if ctl.progress:
        print(f"sphsim: stopped: {reason}; {sim.steps_taken} steps in "
              f"{sim.wall_time_stepping:.2f} s stepping "
              f"({sim.particle_steps_per_second / 1e6:.2f} M particle-steps/s"
              + (f"; {sim.tuner.describe()}" if sim.tuner is not None else "") + ")",
              file=stream)
    return sim
