"""Particles on matplotlib axes: colour fields, the plane of a 3D run, the colour range.

Each particle is drawn one particle spacing across in data units, so a lattice of fluid
tiles the plane at any particle count: as a disc while it spans at least
:data:`DISC_PIXELS` pixels; below that as the pixels nearer to it than to any other
particle (discs of a pixel or two leave a moiré of background between them), except in
a projection, whose depth order this would mix. Up to :data:`SPLAT_ABOVE` discs are one
scatter collection whose marker sizes follow from the axes' transform; more, or
nearest-particle cells, are painted into an image the size of the axes (:func:`splat`):
Agg costs tens of µs a marker (seconds a frame at 10^5), the image a few numpy passes. Fluid particles are coloured by a field (:data:`FIELDS`); walls
are grey beneath them. The colour range (:func:`colour_range`) is the 1st to 99th
percentile of the fluid's values over up to :data:`SAMPLE_FRAMES` frames spread over the
rendered ones, symmetric about zero for signed fields, unless bounds are given. A 3D run
is shown as a slice (the particles within one ``dx`` of a plane, the nearest on top) or a
projection onto x–y (the highest z on top). Bad input is a
:class:`~sphsim.config.ConfigError` with a one-line message. :mod:`sphsim.render` turns
these into animations and frame strips.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .config import ConfigError

__all__ = ["Field", "FIELDS", "ALIASES", "get_field", "parse_slice", "make_view",
           "scan", "colour_range", "colour_map", "make_figure", "splat", "Panel",
           "colour_bar"]

SAMPLE_FRAMES = 24      # frames sampled for the colour range: enough to see the whole run
PERCENTILES = (1.0, 99.0)
WALL_GREY = "0.72"
WALL_RGB = (0.72, 0.72, 0.72)
SPLAT_ABOVE = 20000     # more particles than this are painted into an image (see splat)
DISC_PIXELS = 6.0       # particles less than this many pixels across: nearest-particle cells
NEAREST_REACH = 0.75    # a cell's reach, in diameters: past a lattice cell's corner (0.707)
SUPERSAMPLE = 2         # splat: sub-pixels per pixel and axis, for smooth disc edges


@dataclass(frozen=True)
class Field:
    """A colour field: its colour bar label and unit, ``values(frame, rho0) -> (N,)``.

    ``signed``: centred on zero (a diverging colour map, symmetric range); None: decided by
    the data (signed if its range straddles zero).
    """

    name: str
    label: str
    unit: str
    values: Callable[[dict, float], np.ndarray]
    signed: bool | None = False
    dims: tuple = (2, 3)


def _component(k: int):
    return lambda fr, rho0: fr["velocity"][:, k]


FIELDS = {f.name: f for f in (
    Field("speed", "speed |u|", "m/s",
          lambda fr, rho0: np.linalg.norm(fr["velocity"], axis=1)),
    Field("u_x", "velocity $u_x$", "m/s", _component(0), signed=True),
    Field("u_y", "velocity $u_y$", "m/s", _component(1), signed=True),
    Field("u_z", "velocity $u_z$", "m/s", _component(2), signed=True, dims=(3,)),
    Field("pressure", "pressure p", "Pa", lambda fr, rho0: fr["pressure"], signed=None),
    Field("density", "density ρ", "kg/m³", lambda fr, rho0: fr["density"]),
    Field("density_deviation", "density deviation ρ/ρ₀ − 1", "",
          lambda fr, rho0: fr["density"] / rho0 - 1.0, signed=True),
    Field("kind", "kind", "", lambda fr, rho0: fr["kind"].astype(np.float64)),
)}
ALIASES = {"u": "u_x", "v": "u_y", "w": "u_z", "p": "pressure", "rho": "density",
           "drho": "density_deviation"}
KIND_COLOURS = ("#3b75af", WALL_GREY, "#c44e52", "#55a868", "#8172b2")


def get_field(name: str, dim: int) -> Field:
    """The field called ``name`` (or an alias: u, v, w, p, rho, drho); ConfigError if none."""
    f = FIELDS.get(ALIASES.get(name, name))
    if f is None or dim not in f.dims:
        known = [k for k, v in FIELDS.items() if dim in v.dims]
        near = difflib.get_close_matches(str(name), known + list(ALIASES), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise ConfigError(f"unknown field '{name}' for a {dim}D run{hint}; known: "
                          f"{', '.join(known)}")
    return f


def parse_slice(text: str, dim: int) -> tuple[int, float]:
    """``"z=0.5"`` -> (axis 2, 0.5); ConfigError for anything else or a 2D run."""
    if dim != 3:
        raise ConfigError("--slice and --projection apply to 3D runs only")
    name, sep, value = str(text).partition("=")
    axis = {"x": 0, "y": 1, "z": 2}.get(name.strip().lower())
    try:
        v = float(value)
    except ValueError:
        v = math.nan
    if not sep or axis is None or not math.isfinite(v):
        raise ConfigError(f"--slice expects AXIS=VALUE such as z=0.5, got {text!r}")
    return axis, v


# ---------------------------------------------------------------------------------------
# what is drawn: the plane, the particles in it, their order

@dataclass(frozen=True)
class View:
    """Which two coordinates are drawn, and which particles, in which order."""

    axes: tuple            # the (horizontal, vertical) coordinate indices
    normal: int | None     # the third coordinate (3D), or None
    plane: float | None    # slice: the plane's position along ``normal``; None: projection
    dx: float

    def select(self, x: np.ndarray) -> np.ndarray:
        """Indices of the particles drawn, the ones drawn last (on top) last."""
        if self.normal is None:
            return np.arange(len(x))
        depth = x[:, self.normal]
        if self.plane is None:          # projection: the highest coordinate on top
            return np.argsort(depth, kind="stable")
        dist = np.abs(depth - self.plane)
        keep = np.flatnonzero(dist <= self.dx)
        return keep[np.argsort(-dist[keep], kind="stable")]   # the nearest on top

    @property
    def projection(self) -> bool:
        return self.normal is not None and self.plane is None

    def describe(self) -> str:
        if self.normal is None:
            return ""
        n = "xyz"[self.normal]
        if self.plane is None:
            return f"projected along {n}"
        return f"slice {n} = {self.plane:.4g}"


def make_view(dim: int, dx: float, first: dict, slice_, projection: bool) -> View:
    """The view of a run of dimension ``dim`` from ``slice_`` ("z=0.5" or None) and
    ``projection``; a 3D run with neither: the slice through the middle of the fluid of
    frame ``first`` in z. ConfigError for a bad or empty slice."""
    if dim == 2:
        if slice_ is not None or projection:
            parse_slice("", 2)   # raises: they apply to 3D only
        return View((0, 1), None, None, dx)
    if slice_ is not None and projection:
        raise ConfigError("give --slice or --projection, not both")
    if projection:
        return View((0, 1), 2, None, dx)
    if slice_ is None:
        z = first["position"][first["kind"] == 0, 2]
        z = z if len(z) else first["position"][:, 2]
        return View((0, 1), 2, 0.5 * (float(z.min()) + float(z.max())), dx)
    axis, v = parse_slice(slice_, dim)
    view = View(tuple(k for k in range(3) if k != axis), axis, v, dx)
    lo, hi = first["position"][:, axis].min(), first["position"][:, axis].max()
    if not len(view.select(first["position"])):
        raise ConfigError(f"--slice {slice_}: no particle lies within dx = {dx:.4g} of the "
                          f"plane ({'xyz'[axis]} spans {lo:.4g} … {hi:.4g})")
    return view


# ---------------------------------------------------------------------------------------
# colour range and extent, from frames spread over the rendered ones

def sample_frames(indices: list[int]) -> list[int]:
    """At most :data:`SAMPLE_FRAMES` of ``indices``, evenly spread, the first and last kept."""
    if len(indices) <= SAMPLE_FRAMES:
        return list(indices)
    pick = np.linspace(0, len(indices) - 1, SAMPLE_FRAMES).round().astype(int)
    return [indices[k] for k in np.unique(pick)]


def scan(result, indices, field, view, rho0) -> tuple[np.ndarray, tuple]:
    """Fluid values of ``field`` (all particles for 'kind') and the drawn extent."""
    values, lo, hi = [], np.full(2, np.inf), np.full(2, -np.inf)
    for i in sample_frames(indices):
        fr = result.frame(i)
        sel = view.select(fr["position"])
        xy = fr["position"][sel][:, view.axes]
        if len(xy):
            lo, hi = np.fmin(lo, np.nanmin(xy, 0)), np.fmax(hi, np.nanmax(xy, 0))
        v = field.values(fr, rho0)[sel]
        values.append(v if field.name == "kind" else v[fr["kind"][sel] == 0])
    if not np.all(np.isfinite(np.r_[lo, hi])):
        raise ConfigError(f"no particle to draw ({view.describe() or 'no finite position'})")
    pad = view.dx
    return np.concatenate(values), (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def colour_range(values: np.ndarray, signed: bool | None, vmin=None, vmax=None
                 ) -> tuple[float, float, bool]:
    """(vmin, vmax, signed): the robust range of ``values`` unless given; a given bound is
    kept as it is. Signed: symmetric about zero."""
    v = values[np.isfinite(values)]
    lo, hi = np.percentile(v, PERCENTILES) if len(v) else (0.0, 1.0)
    lo, hi = float(lo), float(hi)
    if signed is None:
        signed = lo < 0.0 < hi
    if signed:
        a = max(abs(lo), abs(hi))
        lo, hi = -a, a
    lo = lo if vmin is None else float(vmin)
    hi = hi if vmax is None else float(vmax)
    if not lo < hi:
        if vmin is not None and vmax is not None:
            raise ConfigError(f"--vmin {vmin:g} must be below --vmax {vmax:g}")
        if vmin is not None or vmax is not None:   # one bound given, the other crosses it
            w = max(abs(lo), abs(hi), 1e-12)
            lo, hi = (lo, lo + w) if vmin is not None else (hi - w, hi)
        else:                                       # a constant field: a band around it
            w = max(abs(lo) * 1e-3, 1e-12)
            lo, hi = lo - w, hi + w
    return lo, hi, bool(signed)


# ---------------------------------------------------------------------------------------
# the figure

def colour_map(field: Field, lo: float, hi: float, signed: bool, kinds: int):
    """The ScalarMappable that turns values into colours: viridis, or RdBu_r (signed),
    over [lo, hi]; for 'kind', one colour per kind 0 … kinds − 1."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize
    if field.name == "kind":
        colours = [KIND_COLOURS[k % len(KIND_COLOURS)] for k in range(kinds)]
        return ScalarMappable(BoundaryNorm(np.arange(kinds + 1) - 0.5, kinds),
                              ListedColormap(colours))
    return ScalarMappable(Normalize(lo, hi), "RdBu_r" if signed else "viridis")


def make_figure(n_panels: int, extent, *, panel_in: float, dpi: float):
    """A figure of ``n_panels`` equal-aspect axes in a row and a colour bar axes; sized so
    each axes box has the extent's aspect (no letter-boxing) and the pixel size is even
    (the H.264 encoder needs it)."""
    from matplotlib.figure import Figure
    wx, wy = extent[1] - extent[0], extent[3] - extent[2]
    s = panel_in / max(wx, wy)
    aw, ah = max(wx * s, 0.8), max(wy * s, 0.8)
    left, gap, right, bottom, top, cbw = 0.75, 0.3, 1.15, 0.5, 0.45, 0.16
    w = left + n_panels * aw + (n_panels - 1) * gap + right
    h = bottom + ah + top
    w = 2 * math.ceil(w * dpi / 2) / dpi
    h = 2 * math.ceil(h * dpi / 2) / dpi
    fig = Figure(figsize=(w, h), dpi=dpi)
    axes = []
    for k in range(n_panels):
        ax = fig.add_axes(((left + k * (aw + gap)) / w, bottom / h, aw / w, ah / h))
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=8, labelleft=k == 0)
        axes.append(ax)
    x0 = left + n_panels * aw + (n_panels - 1) * gap + 0.15
    cax = fig.add_axes((x0 / w, bottom / h, cbw / w, ah / h))
    return fig, axes, cax


def marker_area(ax, diameter: float) -> float:
    """The scatter marker area (points²) of a disc ``diameter`` across in data units."""
    ax.apply_aspect()
    p = ax.transData.transform([(0.0, 0.0), (diameter, 0.0)])
    points = abs(p[1, 0] - p[0, 0]) * 72.0 / ax.figure.dpi
    return max(points, 0.5) ** 2     # at least half a point, so a particle stays visible


def splat(xy_px: np.ndarray, rgb: np.ndarray, size_px: np.ndarray, shape: tuple,
          background, *, nearest: bool = False, supersample: int = SUPERSAMPLE
          ) -> np.ndarray:
    """Paint particles into an image; returns ``shape + (3,)`` floats in [0, 1], row 0 at
    the bottom.

    ``xy_px`` (N, 2): centres in pixels from the image's lower-left corner; ``rgb`` (N, 3);
    ``size_px`` (N,): the particles' diameters. Each pixel is split into ``supersample``²
    sub-pixels, and a pixel is the mean of its sub-pixels. Discs (default): a sub-pixel takes
    the colour of the last particle whose disc holds its centre (at least the sub-pixel
    under each centre, so none vanishes). ``nearest``: the colour of the nearest particle
    within :data:`NEAREST_REACH` diameters (the last of equally near ones): cells that tile
    the plane however the particles lie, where discs of a pixel or two leave a moiré of
    background between them.
    """
    h, w = shape
    s = int(supersample)
    hs, ws = h * s, w * s
    p = np.asarray(xy_px, dtype=np.float64) * s
    size = np.asarray(size_px, dtype=np.float64) * s
    r = np.maximum(size * (NEAREST_REACH if nearest else 0.5), 0.75)
    i0, j0 = np.floor(p[:, 0]).astype(np.int64), np.floor(p[:, 1]).astype(np.int64)
    reach = int(math.ceil(r.max())) if len(p) else 0
    offsets = [(di, dj) for dj in range(-reach, reach + 1) for di in range(-reach, reach + 1)]

    def covered(di, dj):      # the sub-pixels (flat index) within r, their particles, d²
        i, j = i0 + di, j0 + dj
        ex, ey = i + 0.5 - p[:, 0], j + 0.5 - p[:, 1]
        d2 = ex * ex + ey * ey
        k = np.flatnonzero((d2 <= r * r) & (i >= 0) & (i < ws) & (j >= 0) & (j < hs))
        return j[k] * ws + i[k], k, d2[k]

    if nearest:
        best = np.full(hs * ws, np.inf)
        for di, dj in offsets:
            flat, k, d2 = covered(di, dj)
            np.minimum.at(best, flat, d2)
    top = np.full(hs * ws, -1, dtype=np.int64)
    for di, dj in offsets:
        flat, k, d2 = covered(di, dj)
        if nearest:
            win = d2 <= best[flat]
            flat, k = flat[win], k[win]
        np.maximum.at(top, flat, k)
    img = np.empty((hs * ws, 3))
    img[:] = background
    hit = top >= 0
    img[hit] = np.asarray(rgb, dtype=np.float64)[top[hit]]
    return img.reshape(h, s, w, s, 3).mean(axis=(1, 3))


class Panel:
    """One axes of particles: walls in grey beneath the fluid coloured by ``field`` (every
    particle, for 'kind'); the time in the title. ``sizes``: the fluid's and the walls'
    particle spacing, the discs' diameters."""

    def __init__(self, ax, *, field: Field, view: View, mappable, sizes: tuple,
                 label: str, ylabel: bool, antialiased: bool = True):
        self.ax, self.field, self.view, self.mappable = ax, field, view, mappable
        self.sizes, self.label = sizes, label
        self.points = ax.scatter([], [], s=1, linewidths=0, antialiased=antialiased,
                                 zorder=2)
        self.image = None
        names = ("x", "y", "z")
        ax.set_xlabel(f"{names[view.axes[0]]} [m]", fontsize=9)
        if ylabel:
            ax.set_ylabel(f"{names[view.axes[1]]} [m]", fontsize=9)

    def draw(self, fr: dict, rho0: float) -> None:
        """Show frame ``fr`` (a :meth:`sphsim.io.Result.frame` dict)."""
        sel = self.view.select(fr["position"])
        wall = fr["kind"][sel] != 0
        if self.field.name != "kind":       # walls first: beneath the fluid
            sel = np.r_[sel[wall], sel[~wall]]
            wall = np.r_[np.ones(np.count_nonzero(wall), bool),
                         np.zeros(np.count_nonzero(~wall), bool)]
        xy = fr["position"][sel][:, self.view.axes]
        rgb = self.mappable.to_rgba(self.field.values(fr, rho0)[sel])[:, :3]
        if self.field.name != "kind":
            rgb[wall] = WALL_RGB
        diam = np.where(wall, self.sizes[1], self.sizes[0])
        pixels = self._pixels_per_unit() * min(self.sizes)
        # a projection keeps its depth order (the highest on top), and its layers fill the
        # gaps between discs; nearest-particle cells would mix the depths
        nearest = pixels < DISC_PIXELS and not self.view.projection
        if len(sel) > SPLAT_ABOVE or nearest:
            self._draw_image(xy, rgb, diam, nearest=nearest)
        else:
            self._draw_points(xy, rgb, diam)
        self.ax.set_title(f"{self.label}t = {fr['time']:.3f} s  (step {fr['step']})",
                          fontsize=9)

    def _pixels_per_unit(self) -> float:
        self.ax.apply_aspect()
        return self.ax.get_window_extent().width / np.ptp(self.ax.get_xlim())

    def _draw_points(self, xy, rgb, diam) -> None:
        if self.image is not None:
            self.image.set_visible(False)
        self.points.set_visible(True)
        self.points.set_offsets(xy)
        self.points.set_facecolor(rgb)
        areas = {d: marker_area(self.ax, d) for d in set(self.sizes)}
        self.points.set_sizes([areas[d] for d in diam] if len(areas) > 1
                              else [areas[self.sizes[0]]])

    def _draw_image(self, xy, rgb, diam, *, nearest: bool) -> None:
        ax = self.ax
        box = ax.get_window_extent()
        shape = (max(1, round(box.height)), max(1, round(box.width)))
        px = (ax.transData.transform(xy) - (box.x0, box.y0)) * (shape[1] / box.width,
                                                                 shape[0] / box.height)
        img = splat(px, rgb, diam * self._pixels_per_unit(), shape, ax.get_facecolor()[:3],
                    nearest=nearest)
        self.points.set_visible(False)
        if self.image is None:
            self.image = ax.imshow(img, origin="lower", interpolation="nearest", zorder=1,
                                   extent=(*ax.get_xlim(), *ax.get_ylim()), aspect="auto")
        self.image.set_data(img)
        self.image.set_visible(True)


def colour_bar(fig, cax, mappable, field: Field, kinds: int) -> None:
    """The colour bar of ``mappable`` in ``cax``, labelled with the field and its unit."""
    cb = fig.colorbar(mappable, cax=cax)
    if field.name == "kind":
        names = ["fluid", "wall"] + [f"kind {k}" for k in range(2, kinds)]
        cb.set_ticks(range(kinds), labels=names[:kinds])
    unit = f" [{field.unit}]" if field.unit else ""
    cb.set_label(field.label + unit, fontsize=9)
    cb.ax.tick_params(labelsize=8)
