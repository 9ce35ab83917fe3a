"""Case files: a problem described in TOML — geometry, fluid, solids, motions, probes — run
like any built-in case (``sphsim run my_tank.toml --out DIR``, ``sphsim check my_tank.toml``).

A case file is data only: it is parsed, never evaluated. Every key is checked against the
schema (:data:`SCHEMA`, listed in ``docs/reference/case-files.md``); a wrong key, a wrong type, a value
outside its range, an empty or overlapping region is refused with one line that names the
key and its line in the file. ``--set section.key=value`` overrides any key on the command
line (the value read as a TOML value, e.g. ``--set resolution.dx=0.005``).

What the file describes becomes a :class:`~sphsim.case.Setup` as a built-in case's does:

- fluid regions (shapes of :mod:`sphsim.geometry`, their union) filled on a lattice of
  spacing dx, cell-centred from the origin; the free surface is where the regions end; with
  gravity the initial density is hydrostatic below the fluid's top in each lattice column;
- solids (any shape; ``tank`` for the walls around a box) made of wall particles in layers
  inside their surface, as deep as the kernel's support, at the fluid spacing with unit
  normals and depths (Adami walls) or at half of it (the §2 Lennard-Jones walls);
- moving solids (:mod:`sphsim.motion`), probes (:mod:`sphsim.probes`), and a reference
  to compare with (:mod:`sphsim.references`);
- the sound speed, when ``auto``, 10 × the flow's velocity scale: the largest of √(2 g H)
  (H the fluid's height), the initial speeds and the solids' speeds over the run.
"""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .case import Case, Setup, Solid
from .config import ConfigError

__all__ = ["CaseFile", "SCHEMA", "load_document"]

_NUM = (int, float)

# section → key → (type, required, meaning); type: "num", "int", "str", "bool", "vec",
# "shape", "list", "strs", "num|auto"
SCHEMA: dict[str, dict[str, tuple]] = {
    "case": {
        "name": ("str", False, "the case's name (default: the file's name)"),
        "description": ("str", False, "one line saying what the case is"),
        "dim": ("int", True, "2 or 3"),
    },
    "domain": {
        "periodic": ("table", False, "periodic axes and their lengths, e.g. {x = 2.0}; "
                                     "the periodic box starts at 0"),
    },
    "fluid": {
        "rho0": ("num", True, "reference density [kg/m³]"),
        "nu": ("num", False, "kinematic viscosity [m²/s] (default 0)"),
        "c0": ("num|auto", False, "numerical sound speed [m/s] (auto: 10 × velocity scale)"),
        "velocity_scale": ("num|auto", False, "the flow's velocity scale [m/s] (auto: see "
                                              "the module docstring)"),
        "gravity": ("vec", False, "body acceleration [m/s²] (default 0)"),
        "tait_xi": ("num", False, "Tait exponent ξ (default 7)"),
        "tait_C": ("num", False, "Tait constant C (default −1: p = 0 at ρ0, a free "
                                 "surface)"),
        "hydrostatic": ("bool", False, "start with the hydrostatic density (default: true "
                                       "with gravity)"),
        "region": ("list", True, "[[fluid.region]] tables: a shape, optional velocity"),
    },
    "resolution": {
        "dx": ("num", True, "fluid particle spacing [m]"),
        "h_over_dx": ("num", False, "smoothing length / dx (default 1.5)"),
        "kernel": ("str", False, "smoothing kernel (default wendland_c2)"),
    },
    "scheme": {
        "wall": ("str", False, "wall model: adami (default), lj, adami_mirror"),
        "density_diffusion": ("str", False, "none, molteni, fourtakas or antuono "
                                            "(default with gravity: fourtakas)"),
        "delta": ("num", False, "δ of the density diffusion (default 0.1)"),
        "shifting": ("num", False, "particle-shifting coefficient A (default 0: off)"),
        "k": ("num", False, "exponent of the k-family operators, §4.1 (default 1)"),
        "viscous": ("str", False, "central (default, §5) or morris"),
        "viscosity_correction": ("str", False, "none (default), lattice, isotropic"),
        "lj_D": ("num", False, "Lennard-Jones strength [m²/s²] (default: the model's)"),
        "reorder_every": ("int", False, "steps between cell-order sorts (default 500)"),
        "density_filter_every": ("int", False, "steps between Shepard density filters "
                                               "(default 0: off)"),
    },
    "run": {
        "t_end": ("num", True, "simulated end time [s]"),
        "dt": ("num|auto", False, "fixed time step [s] (auto: the stability limit)"),
        "accept_unstable_dt": ("bool", False, "run a fixed dt above the stability limit"),
        "max_density_deviation": ("num", False, "the health check's bound on |ρ/ρ0 − 1| "
                                                "(default 0.10)"),
        "device": ("str", False, "cpu (default) or cuda (the optional extra sphsim[gpu])"),
        "precision": ("str", False, "float64 (default) or float32 storage on the device"),
    },
    "output": {
        "interval": ("num", True, "simulated time between output frames [s]"),
    },
    "solid": {"_list": True,
              "name": ("str", True, "the solid's name (probes and messages use it)"),
              "shape": ("shape", True, "its shape (see shapes)"),
              "velocity": ("vec", False, "a constant surface velocity for a solid at rest "
                                         "(a belt, a lid)"),
              "motion": ("table", False, "[solid.motion]: prescribed motion")},
    "probe": {"_list": True,
              "type": ("str", True, "point, gauge, force or energy"),
              "name": ("str", False, "the probe's file name (default: type and index)"),
              "at": ("vec", False, "point: the position; gauge: x (2D) or (x, z) (3D)"),
              "fields": ("strs", False, "point: pressure, velocity, density (default "
                                        "pressure, velocity)"),
              "solid": ("str", False, "force: the solid's name"),
              "every": ("num", False, "simulated time between samples (default: the output "
                                      "interval)")},
    "reference": {"_open": True,
                  "type": ("str", True, "a reference of sphsim.references (its own keys "
                                        "are checked by it)")},
}

SHAPES = {
    "box": ("lo", "hi"), "circle": ("centre", "radius"), "sphere": ("centre", "radius"),
    "cylinder": ("p0", "p1", "radius"), "polygon": ("vertices",),
    "extruded_polygon": ("vertices", "z"), "halfspace": ("point", "normal"),
    "stl": ("file",), "tank": ("lo", "hi"),
}
_SHAPE_OPTIONAL = {"tank": ("open",), "stl": ("scale", "offset")}
MOTION_KEYS = {"type", "law", "velocity", "amplitude", "period", "phase", "ramp", "file",
               "centre", "axis", "duration"}


# -- reading, with the line of every key ------------------------------------------------------

def _key_lines(text: str) -> dict[str, int]:
    """Line numbers (1-based) of every key path in a TOML text: 'solid[1].motion.law'."""
    lines: dict[str, int] = {}
    table = ""
    counts: dict[str, int] = {}
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        m = re.match(r"^\[\[\s*([^\]]+?)\s*\]\]$", line)
        if m:        # [[a.b]]: a new item of the array a.b (a resolved to its current item)
            name = m.group(1)
            parent, _, last = name.rpartition(".")
            base = f"{_resolve_prefix(parent, counts)}.{last}" if parent else last
            i = counts.get(base, -1) + 1
            counts[base] = i
            table = f"{base}[{i}]"
            lines.setdefault(table, n)
            continue
        m = re.match(r"^\[\s*([^\]]+?)\s*\]$", line)
        if m:
            table = _resolve_prefix(m.group(1), counts)
            lines.setdefault(table, n)
            continue
        m = re.match(r"^([A-Za-z0-9_\-\"']+)\s*=", line)
        if m:
            key = m.group(1).strip("\"'")
            lines.setdefault(f"{table}.{key}" if table else key, n)
    return lines


def _resolve_prefix(name: str, counts: dict[str, int]) -> str:
    """'solid.motion' inside the current [[solid]] → 'solid[i].motion'."""
    parts = name.split(".")
    out = ""
    for p in parts:
        out = f"{out}.{p}" if out else p
        if out in counts:
            out = f"{out}[{counts[out]}]"
    return out


def load_document(path, text: str | None = None) -> tuple[dict, dict[str, int], str]:
    """(the parsed document, the line of each key, the text) of a case file."""
    p = Path(path)
    if text is None:
        try:
            text = p.read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise ConfigError(f"case file '{path}' does not exist") from None
        except (IsADirectoryError, PermissionError):
            raise ConfigError(f"case file '{path}' is not a readable file") from None
        except UnicodeDecodeError:
            raise ConfigError(f"case file '{path}' is not UTF-8 text") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    return doc, _key_lines(text), text


class _Reader:
    """Checked access to a case file's values; every error names the key and its line."""

    def __init__(self, path, lines):
        self.path = str(path)
        self.lines = lines

    def where(self, key: str) -> str:
        k = key
        while k:
            if k in self.lines:
                return f"{self.path}:{self.lines[k]}"
            k = k.rsplit(".", 1)[0] if "." in k else ""
        return self.path

    def fail(self, key: str, msg: str):
        raise ConfigError(f"{self.where(key)}: '{key}' {msg}")

    def num(self, key, v, *, lo=None, hi=None, positive=False, integer=False):
        if isinstance(v, bool) or not isinstance(v, _NUM):
            self.fail(key, f"must be a number, got {v!r}")
        if integer and not float(v).is_integer():
            self.fail(key, f"must be an integer, got {v!r}")
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        if positive and not v > 0:
            self.fail(key, f"must be positive, got {v!r}")
        if lo is not None and v < lo or hi is not None and v > hi:
            self.fail(key, f"must lie in [{lo}, {hi}], got {v!r}")
        return int(v) if integer else float(v)

    def vec(self, key, v, dim=None):
        if not isinstance(v, list) or not v:
            self.fail(key, f"must be a list of numbers, got {v!r}")
        out = [self.num(f"{key}", c) for c in v]
        if dim is not None and len(out) != dim:
            self.fail(key, f"must have {dim} components (the case's dim), got {len(out)}")
        return np.array(out)

    def string(self, key, v, choices=None):
        if not isinstance(v, str):
            self.fail(key, f"must be a string, got {v!r}")
        if choices is not None and v not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, key, v):
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {v!r}")
        return v

    def table(self, key, v, allowed):
        if not isinstance(v, dict):
            self.fail(key, f"must be a table, got {v!r}")
        for k in v:
            if k not in allowed:
                import difflib
                near = difflib.get_close_matches(k, list(allowed), n=1, cutoff=0.5)
                hint = f" (did you mean '{near[0]}'?)" if near else ""
                self.fail(f"{key}.{k}" if key else k, f"is not a known key{hint}; known: "
                                                      f"{', '.join(sorted(allowed))}")
        return v


def _check_schema(doc: dict, r: _Reader) -> None:
    """Unknown sections and keys, missing required keys, types of the simple keys."""
    for sec, val in doc.items():
        if sec not in SCHEMA:
            r.table("", {sec: val}, SCHEMA)
        spec = SCHEMA[sec]
        entries = val if spec.get("_list") else [val]
        if spec.get("_list") and not isinstance(val, list):
            r.fail(sec, f"must be written as [[{sec}]] tables")
        for i, ent in enumerate(entries):
            key = f"{sec}[{i}]" if spec.get("_list") else sec
            if not spec.get("_open"):
                r.table(key, ent, {k for k in spec if not k.startswith("_")})
            elif not isinstance(ent, dict):
                r.fail(key, "must be a table")
            for k, desc in spec.items():
                if k.startswith("_"):
                    continue
                typ, req, _ = desc
                if req and k not in ent:
                    r.fail(f"{key}.{k}", "is required")
                if k not in ent:
                    continue
                v, kk = ent[k], f"{key}.{k}"
                if typ == "num":
                    r.num(kk, v)
                elif typ == "int":
                    r.num(kk, v, integer=True)
                elif typ == "str":
                    r.string(kk, v)
                elif typ == "bool":
                    r.boolean(kk, v)
                elif typ == "vec":
                    r.vec(kk, v)
                elif typ == "num|auto":
                    if v != "auto":
                        r.num(kk, v, positive=True)
                elif typ == "strs":
                    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
                        r.fail(kk, f"must be a list of strings, got {v!r}")
    for sec in ("case", "fluid", "resolution", "run", "output"):
        if sec not in doc:
            r.fail(sec, f"is missing: a case file needs [{sec}]")


# -- shapes -------------------------------------------------------------------------------------

def _shape(spec, key: str, r: _Reader, dim: int, base: Path, *, thickness: float = 0.0):
    """A geometry shape from its table ``{shape = "box", lo = [...], hi = [...]}`` with
    optional ``minus`` / ``plus`` lists of shapes (difference, union)."""
    from . import geometry as g
    if not isinstance(spec, dict):
        r.fail(key, f"must be a shape table such as {{shape = \"box\", lo = [0, 0], "
                    f"hi = [1, 1]}}, got {spec!r}")
    kind = r.string(f"{key}.shape", spec.get("shape"), tuple(SHAPES))
    need = SHAPES[kind]
    allowed = set(need) | set(_SHAPE_OPTIONAL.get(kind, ())) | {"shape", "minus", "plus"}
    r.table(key, spec, allowed)
    for k in need:
        if k not in spec:
            r.fail(f"{key}.{k}", f"is required for a {kind}")
    v = lambda k, d=dim: r.vec(f"{key}.{k}", spec[k], d)  # noqa: E731
    pos = lambda k: r.num(f"{key}.{k}", spec[k], positive=True)  # noqa: E731
    dims = {"circle": 2, "polygon": 2, "sphere": 3, "cylinder": 3, "extruded_polygon": 3,
            "stl": 3}
    if kind in dims and dims[kind] != dim:
        r.fail(f"{key}.shape", f"'{kind}' is a {dims[kind]}D shape; the case is {dim}D")
    if kind in ("box", "tank"):
        lo, hi = v("lo"), v("hi")
        if np.any(hi <= lo):
            r.fail(f"{key}.hi", f"must exceed lo on every axis (lo {lo.tolist()}, hi "
                                f"{hi.tolist()}): the box is empty")
        if kind == "box":
            s = g.Box(lo, hi)
        else:
            s = _tank(g, lo, hi, spec.get("open", ["y+"]), thickness, key, r)
    elif kind in ("circle", "sphere"):
        s = (g.Circle if kind == "circle" else g.Sphere)(v("centre"), pos("radius"))
    elif kind == "cylinder":
        s = g.Cylinder(v("p0"), v("p1"), pos("radius"))
    elif kind in ("polygon", "extruded_polygon"):
        verts = spec["vertices"]
        if not isinstance(verts, list) or len(verts) < 3:
            r.fail(f"{key}.vertices", "must list at least three [x, y] points")
        pts = np.array([r.vec(f"{key}.vertices", p, 2) for p in verts])
        if kind == "polygon":
            s = g.Polygon(pts)
        else:
            z = r.vec(f"{key}.z", spec["z"], 2)
            if z[1] <= z[0]:
                r.fail(f"{key}.z", "must be [z0, z1] with z1 > z0")
            s = g.ExtrudedPolygon(pts, z[0], z[1])
    elif kind == "halfspace":
        s = g.HalfSpace(v("point"), v("normal"))
    else:  # stl
        f = Path(r.string(f"{key}.file", spec["file"]))
        s = g.Mesh.from_stl(f if f.is_absolute() else base / f)
    for op, lst in (("plus", spec.get("plus", [])), ("minus", spec.get("minus", []))):
        if not isinstance(lst, list):
            r.fail(f"{key}.{op}", "must be a list of shape tables")
        for j, sub in enumerate(lst):
            t = _shape(sub, f"{key}.{op}[{j}]", r, dim, base, thickness=thickness)
            s = (s | t) if op == "plus" else (s - t)
    return s


def _tank(g, lo, hi, open_sides, thickness, key, r):
    """The walls around the box [lo, hi], ``thickness`` deep, except on the open sides
    ('x-', 'x+', 'y-', 'y+', 'z-', 'z+'; default the top, 'y+')."""
    if not isinstance(open_sides, list):
        r.fail(f"{key}.open", "must be a list of sides such as [\"y+\"]")
    d = lo.size
    sides = [f"{a}{s}" for a in "xyz"[:d] for s in "-+"]
    inner_lo, inner_hi = lo.copy(), hi.copy()
    outer_lo, outer_hi = lo - thickness, hi + thickness
    for side in open_sides:
        r.string(f"{key}.open", side, sides)
        ax = "xyz".index(side[0])
        if side[1] == "-":      # no wall on this side: the walls end at the box's face
            inner_lo[ax] = lo[ax] - 2 * thickness - 1.0
            outer_lo[ax] = lo[ax]
        else:
            inner_hi[ax] = hi[ax] + 2 * thickness + 1.0
            outer_hi[ax] = hi[ax]
    tank = g.Box(outer_lo, outer_hi) - g.Box(inner_lo, inner_hi)
    # the walls mirror across the wetted surface (normals and depths from the inner box),
    # not across the tank's dry outside
    tank.wetted = g.Box(inner_lo, inner_hi)
    return tank


# -- the case -----------------------------------------------------------------------------------

class CaseFile(Case):
    """A case described by a TOML file (see the module docstring)."""

    def __init__(self, path, doc: dict, lines: dict, text: str):
        self.path, self.doc, self.lines, self.text = Path(path), doc, lines, text
        self.r = _Reader(path, lines)
        _check_schema(doc, self.r)
        c = doc["case"]
        self.name = c.get("name", self.path.stem)
        self.description = c.get("description", f"case file {self.path.name}")
        self.dim = self.r.num("case.dim", c["dim"], integer=True)
        if self.dim not in (2, 3):
            self.r.fail("case.dim", f"must be 2 or 3, got {self.dim}")
        self.spec = str(self.path.resolve())
        self.params = []
        ref, self._reference = doc.get("reference"), None
        if ref is not None:
            from .references import get_reference
            try:
                self._reference = get_reference(ref, self.dim)
            except ConfigError as e:
                raise ConfigError(f"{self.r.where('reference.type')}: {e}") from None

    @classmethod
    def load(cls, path, text: str | None = None) -> "CaseFile":
        doc, lines, text = load_document(path, text)
        return cls(path, doc, lines, text)

    # -- configuration: the document itself, with dotted overrides -----------------------
    def configure(self, *layers: dict) -> dict:
        doc = _deep_copy(self.doc)
        for layer in layers:
            for k, v in (layer or {}).items():
                if k == "nx":
                    raise ConfigError(f"a case file sets its resolution by dx: --set "
                                      f"resolution.dx=VALUE (not --nx); {self.path} has dx = "
                                      f"{self.doc['resolution']['dx']}")
                k = "run." + k if k == "accept_unstable_dt" else k   # --force's key, in [run]
                _set_dotted(doc, k, v, self.r)
        if any(layers):
            _check_schema(doc, self.r)
        return doc

    def restore(self, stored: dict) -> dict:
        """The document a run stored (the file's, with its overrides), checked again."""
        doc = _deep_copy(stored)
        _check_schema(doc, self.r)
        return doc

    def with_end_time(self, cfg: dict, t_end: float) -> dict:
        doc = _deep_copy(cfg)
        doc["run"]["t_end"] = t_end
        return doc

    def checkpoint_meta(self) -> dict:
        return {"case": self.spec, "case_text": self.text}

    def end_time(self, cfg: dict) -> float:
        return float(cfg["run"]["t_end"])

    def run_parameters(self, cfg: dict) -> dict:
        """``cfg`` less ``[reference]`` (how a result is compared, not how it is made)."""
        return {k: v for k, v in cfg.items() if k != "reference"}

    @property
    def has_reference(self) -> bool:
        return self._reference is not None

    @property
    def validations(self) -> dict:
        return {} if self._reference is None else self._reference.validations(self)

    def validate(self, result_dir, *, stream=None) -> list[dict]:
        return [] if self._reference is None else self._reference.compare(self, result_dir,
                                                                           stream=stream)

    # -- building ---------------------------------------------------------------------------
    def build(self, cfg: dict) -> Setup:
        from .casebuild import build_from_document
        return build_from_document(self, cfg)


def _deep_copy(d):
    if isinstance(d, dict):
        return {k: _deep_copy(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_deep_copy(v) for v in d]
    return d


def _set_dotted(doc: dict, key: str, value: Any, r: _Reader) -> None:
    """``doc[a][b] = value`` for key 'a.b' (list items as 'solid.0.name' or 'solid[0].name');
    a string value is read as a TOML value where it is one ('0.005', '[0, 1]', 'true')."""
    if isinstance(value, str):
        try:
            value = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            pass
    parts = [p for p in re.split(r"[.\[\]]+", key) if p]
    if len(parts) < 2:
        raise ConfigError(f"--set on a case file takes section.key=value (e.g. "
                          f"resolution.dx=0.005), got '{key}'")
    node = doc
    for p in parts[:-1]:
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                raise ConfigError(f"--set {key}: no item {p} in that list")
            node = node[int(p)]
        else:
            if p not in node:
                node[p] = {}
            node = node[p]
    if isinstance(node, list) or not isinstance(node, dict):
        raise ConfigError(f"--set {key}: not a key of a table")
    node[parts[-1]] = value
