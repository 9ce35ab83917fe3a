"""The case contract: what sphsim needs of a problem, and how it finds one by name.

A case is geometry + parameters + reference, not a script. To sphsim it is a :class:`Case`:

- ``name``, ``description`` (one line) and ``params`` — typed, with units, ranges and
  defaults (:class:`~sphsim.config.Param`; a default of ``None`` shown as ``auto`` is derived
  from the user's other parameters by ``build``, which says how in ``Setup.derived``);
- ``build(cfg) -> Setup`` — everything a run needs: the particles, the model (kernel, wall
  model, equation of state), the particle shifting, the integrator's options, the time step
  and the limit that sets it, the end time, the output interval, the stop criteria, the
  moving solids, the probes, and the region and solids the leak check must know;
- ``validate(result_dir) -> rows`` — the one place where a case compares a result with its
  reference (exact, converged or published); ``sphsim validate`` and ``make validate`` only
  call it. ``validations`` names the runs ``make validate`` makes (row name → parameters).

Three ways to write one: a module with ``NAME``, ``DESCRIPTION``, ``PARAMS``, ``build`` and
optionally ``validate`` and ``VALIDATIONS`` (every built-in case; :class:`ModuleCase` adapts
it); a subclass of :class:`Case`; or a case file in TOML (:mod:`sphsim.casefile`), for
problems that geometry and parameters alone describe.

:func:`find` looks a case up: a path to a ``.toml`` case file or a ``.py`` module, a built-in
name (:data:`sphsim.cases.REGISTRY`), or a name that an installed package registers in the
``sphsim.cases`` entry-point group (its value a module, a Case subclass or a Case instance):

.. code-block:: toml

    [project.entry-points."sphsim.cases"]
    my_tank = "mypackage.my_tank"
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .config import ConfigError, Param, resolve
from .monitors import MAX_DENSITY_DEVIATION

__all__ = ["Case", "ModuleCase", "Setup", "Solid", "find", "names", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "sphsim.cases"


@dataclass
class Solid:
    """A solid body of a case, for the leak check: its ``shape`` (anything with ``sdf(x)``,
    negative inside, :mod:`sphsim.geometry`), the depth ``margin`` a fluid particle may reach
    into it (half the wall spacing: the centres of the first wall layer), and its ``motion``
    (:class:`~sphsim.motion.SolidMotion`) if it moves; ``indices``: its particles' rows
    among the wall particles (the state's rows less the fluid count)."""

    name: str
    shape: Any
    margin: float
    motion: Any = None
    indices: Any = None


@dataclass
class Setup:
    """What :meth:`Case.build` returns: a state and a model ready to run, and how.

    ``shifting``: a :class:`~sphsim.shifting.Shifting` or None; ``density_filter_every``:
    Shepard density filter period in steps (0: off); ``reorder_every``: steps between
    sorts of the fluid into cell order (0: never); ``motions``: the prescribed motions of
    solids (:mod:`sphsim.motion`), applied by the integrator; ``probes``: measurements
    written as time series (:mod:`sphsim.probes`); ``domain``: (lo, hi) per axis where the
    fluid must stay — the centres of the first wall layer (NaN: unbounded); ``solids``:
    shapes (:mod:`sphsim.geometry`) the fluid must not enter (the leak check);
    ``derived``: the derived parameters, and under ``"auto"`` how each automatic default
    was derived (printed at start-up); ``max_density_deviation``: the case's bound on
    |ρ/ρ0 − 1| for the health check (:mod:`sphsim.monitors`); ``device`` and ``precision``:
    where the run steps unless the command line says (``cpu`` / ``cuda``, :mod:`sphsim.gpu`);
    ``final_output``: (window, interval), denser frames over the run's last window
    (:meth:`output_schedule`)."""

    state: Any
    model: Any
    dt: float
    dt_limit: str
    t_end: float
    output_interval: float | None = None
    shifting: Any = None
    density_filter_every: int = 0
    reorder_every: int = 500
    derived: dict = field(default_factory=dict)
    reference: Callable | None = None
    stop_criteria: list = field(default_factory=list)
    domain: tuple | None = None
    solids: list = field(default_factory=list)
    motions: list = field(default_factory=list)
    probes: list = field(default_factory=list)
    max_density_deviation: float = MAX_DENSITY_DEVIATION
    device: str = "cpu"
    precision: str = "float64"
    final_output: tuple | None = None

    def output_schedule(self):
        """When frames are written: every ``output_interval`` of simulated time, and with
        ``final_output = (window, interval)`` every ``interval`` over the last ``window``
        before ``t_end`` as well (where a validation averages over that window)."""
        from .simulation import EveryTime
        fine = None
        if self.final_output is not None:
            window, every = self.final_output
            fine = (self.t_end - window, every)
        return EveryTime(self.output_interval, fine=fine)

    def density_bound(self, requested: float | None = None) -> float:
        """The density deviation |ρ/ρ0 − 1| past which the health check stops the run: the
        one ``requested`` (the command line's), else the case's own."""
        return self.max_density_deviation if requested is None else float(requested)

    def integrator(self):
        """The Störmer–Verlet integrator of this set-up (§3), with its shifting, density
        filter and solid motions."""
        from .integrators import StormerVerlet
        return StormerVerlet(self.model, self.shifting,
                             density_filter_every=self.density_filter_every,
                             motions=self.motions)

    def simulation(self, *, steps: int | None = None, threads="auto"):
        """A :class:`~sphsim.simulation.Simulation` that runs this set-up as ``sphsim run``
        does (the same integrator, shifting, reordering and stop criteria), without writers:
        add them with ``add_writer`` / ``add_callback``."""
        from .simulation import Simulation
        sim = Simulation(self.model, self.state, dt=self.dt, t_end=self.t_end, steps=steps,
                         integrator=self.integrator(), threads=threads,
                         reorder_every=self.reorder_every)
        for crit, sched in self.stop_criteria:
            sim.add_callback(crit, sched)
        return sim


class Case:
    """A problem sphsim can run (see the module docstring). Subclass it, or write a module
    and let :class:`ModuleCase` adapt it."""

    name: str = ""
    description: str = ""
    params: list[Param] = []
    validations: dict[str, dict] = {}
    # run-control options for the validation runs (e.g. {"on_blowup": "warn"})
    validation_run: dict = {}
    # how find() reaches this case again (a resumed run looks it up by this)
    spec: str = ""

    def configure(self, *layers: dict) -> dict:
        """The parameters: defaults, then each layer in turn, converted and checked."""
        return resolve(self.params, *layers)

    def restore(self, stored: dict) -> dict:
        """The configuration a run stored (in its checkpoint), checked again for a resume."""
        return self.configure(stored)

    def with_end_time(self, cfg: dict, t_end: float) -> dict:
        """``cfg`` with the end time replaced (``--t-end``)."""
        return {**cfg, "t_end": t_end}

    def end_time(self, cfg: dict) -> float | None:
        """The simulated end time ``cfg`` asks for (None: derived by the case's build)."""
        t = cfg.get("t_end")
        return None if t is None else float(t)

    def run_parameters(self, cfg: dict) -> dict:
        """The part of ``cfg`` that decides the run (what two runs must share to be the
        same run); here all of it."""
        return cfg

    def build(self, cfg: dict) -> Setup:
        raise NotImplementedError

    def validate(self, result_dir, *, stream=None) -> list[dict]:
        """Rows comparing the result in ``result_dir`` with the case's reference: dicts with
        ``validation``, ``reference`` (what kind: "exact", "theory", "converged",
        "published" or "none"), ``metric``, ``value``, ``target``, ``pass`` and
        ``resolution`` (and optionally ``figure``, a path relative to the result
        directory's parent). A case without a reference returns no rows."""
        return []

    @property
    def has_reference(self) -> bool:
        """Whether the case compares a result with a reference (overrides ``validate``)."""
        return type(self).validate is not Case.validate

    def checkpoint_meta(self) -> dict:
        """What a checkpoint stores to find this case again on resume."""
        return {"case": self.spec or self.name}


class ModuleCase(Case):
    """A case written as a module: ``NAME``, ``DESCRIPTION``, ``PARAMS``, ``build(cfg)``, and
    optionally ``validate(result_dir, *, stream=None)``, ``VALIDATIONS`` and
    ``VALIDATION_RUN``."""

    def __init__(self, module, spec: str | None = None):
        missing = [a for a in ("NAME", "DESCRIPTION", "PARAMS", "build")
                   if not hasattr(module, a)]
        if missing:
            raise ConfigError(f"case module '{module.__name__}' lacks {', '.join(missing)} "
                              f"(a case module defines NAME, DESCRIPTION, PARAMS and build)")
        self.module = module
        self.name = module.NAME
        self.description = module.DESCRIPTION
        self.params = module.PARAMS
        self.validations = getattr(module, "VALIDATIONS", {})
        self.validation_run = getattr(module, "VALIDATION_RUN", {})
        self.spec = spec or self.name

    def build(self, cfg: dict) -> Setup:
        return self.module.build(cfg)

    def validate(self, result_dir, *, stream=None) -> list[dict]:
        fn = getattr(self.module, "validate", None)
        return [] if fn is None else fn(result_dir, stream=stream)

    @property
    def has_reference(self) -> bool:
        return hasattr(self.module, "validate")

    def __getattr__(self, name):
        # the module's own functions (its exact solution, its helpers) through the case
        if name == "module":
            raise AttributeError(name)
        return getattr(self.module, name)

    def __repr__(self):
        return f"<case {self.name} ({self.module.__name__})>"


def _as_case(obj, spec: str) -> Case:
    """A Case from what a file or an entry point provides: a Case, a Case subclass, or a
    module (whose ``CASE`` attribute, if any, is the case)."""
    if isinstance(obj, Case):
        obj.spec = obj.spec or spec
        return obj
    if isinstance(obj, type) and issubclass(obj, Case):
        c = obj()
        c.spec = c.spec or spec
        return c
    if hasattr(obj, "CASE"):
        return _as_case(obj.CASE, spec)
    return ModuleCase(obj, spec)


def _from_python_file(path: Path) -> Case:
    if not path.is_file():
        raise ConfigError(f"case file '{path}' does not exist")
    name = f"sphsim_user_case_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except ConfigError:
        raise
    except Exception as e:  # the user's code: say where, in one line
        raise ConfigError(f"case module '{path}' failed to import: "
                          f"{type(e).__name__}: {e}") from None
    return _as_case(module, str(path.resolve()))


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def names() -> list[str]:
    """The built-in cases, then those installed packages register."""
    from .cases import REGISTRY
    return list(REGISTRY) + sorted(n for n in _entry_points() if n not in REGISTRY)


def find(spec: str, *, text: str | None = None) -> Case:
    """The case ``spec`` names: a ``.toml`` case file, a ``.py`` module, a built-in name or an
    entry point. ``text``: a case file's contents as stored with a run (a resume does not
    depend on the file being unchanged). ConfigError (one line) if there is none."""
    from .cases import REGISTRY
    spec = str(spec)
    if spec.endswith(".toml"):
        from .casefile import CaseFile
        return CaseFile.load(spec, text=text)
    if spec.endswith(".py"):
        return _from_python_file(Path(spec))
    if spec in REGISTRY:
        return ModuleCase(importlib.import_module(REGISTRY[spec]), spec)
    eps = _entry_points()
    if spec in eps:
        try:
            obj = eps[spec].load()
        except Exception as e:
            raise ConfigError(f"case '{spec}' (entry point {eps[spec].value}) failed to "
                              f"load: {type(e).__name__}: {e}") from None
        return _as_case(obj, spec)
    import difflib
    near = difflib.get_close_matches(spec, names(), n=1, cutoff=0.5)
    hint = f"; did you mean '{near[0]}'?" if near else ""
    raise ConfigError(f"unknown case '{spec}'{hint} (known: {', '.join(names())}; or give a "
                      f"path to a .toml case file or a .py case module)")
