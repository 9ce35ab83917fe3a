"""``sphsim render DIR``: an animation (GIF, MP4) or a strip of chosen frames (PNG).

:func:`render` reads a result directory (:func:`sphsim.io.open_result`) and draws its
frames with :mod:`sphsim.plotting`: particles as discs one particle spacing across, fluid
coloured by a field over one colour range for the whole animation, walls in grey beneath,
the time in the title. GIFs are written with matplotlib's PillowWriter (Pillow ships with
matplotlib) on one palette for all frames; MP4 with the ffmpeg binary of the optional
``video`` extra (imageio-ffmpeg). A progress bar (frames done / total, ETA) goes to
stderr. ``add_parser`` and ``run_from_args`` are the ``render`` subcommand. Every problem
with the input is a :class:`~sphsim.config.ConfigError` (an :class:`~sphsim.io.OutputError`
for a missing or damaged result) with a one-line message.
"""
from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import plotting as pl
from .config import ConfigError

__all__ = ["render", "add_parser", "run_from_args", "FORMATS"]

FORMATS = ("gif", "mp4", "png")
MP4_HINT = "MP4 output needs the 'video' extra: pip install 'sphsim[video]' (imageio-ffmpeg)"


# ---------------------------------------------------------------------------------------
# progress and writers

class _Progress:
    """``label [#####.....] 12/40 frames  ETA 3 s`` on a stream: redrawn in place on a
    terminal (at most 5 times a second), a line every tenth of the frames otherwise."""

    def __init__(self, total: int, label: str, stream, enabled: bool):
        self.total, self.label, self.stream, self.enabled = total, label, stream, enabled
        self.t0 = self.last = time.perf_counter()
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.next_line = 0

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        end = done == self.total
        if self.tty and not end and now - self.last < 0.2:
            return
        if not self.tty and not end and done < self.next_line:
            return
        self.last, self.next_line = now, done + max(1, self.total // 10)
        rate = (now - self.t0) / done if done else 0.0
        bar = "#" * round(20 * done / self.total)
        eta = f"{rate * (self.total - done):.0f} s" if done else "?"
        text = f"{self.label} [{bar:<20}] {done}/{self.total} frames  ETA {eta}"
        if end:
            text = f"{self.label} [{bar}] {done}/{self.total} frames in {now - self.t0:.1f} s"
        self.stream.write(("\r" + text + ("\n" if end else "")) if self.tty else text + "\n")
        self.stream.flush()


def _gif_writer(fps: float, colours: np.ndarray):
    """matplotlib's PillowWriter with one palette for every frame and no dithering: the
    colour map sampled at len(colours) points, the rest of the 256 entries the median-cut
    colours of the first frame (walls, text, antialiased edges). Pillow's own conversion
    uses a fixed web palette that bands the colour map. Each frame is kept as palette
    indices, one byte a pixel."""
    from matplotlib.animation import PillowWriter
    from PIL import Image

    class GifWriter(PillowWriter):
        palette = None

        def grab_frame(self, **savefig_kwargs):
            super().grab_frame(**savefig_kwargs)
            frame = self._frames[-1].convert("RGB")
            if self.palette is None:
                rest = frame.quantize(colors=256 - len(colours),
                                      method=Image.Quantize.MEDIANCUT,
                                      dither=Image.Dither.NONE).getpalette()
                entries = np.round(255 * colours[:, :3]).astype(np.uint8).ravel().tolist()
                self.palette = Image.new("P", (1, 1))
                self.palette.putpalette((entries + rest)[:768])
            self._frames[-1] = frame.quantize(palette=self.palette, dither=Image.Dither.NONE)

        def finish(self):
            self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                                 duration=round(1000 / self.fps), loop=0)

    return GifWriter(fps=fps)


def _movie_writer(fmt: str, fps: float, colours: np.ndarray):
    from matplotlib import animation
    if fmt == "gif":
        return _gif_writer(fps, colours)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ConfigError(MP4_HINT) from None

    class Writer(animation.FFMpegWriter):   # the extra's ffmpeg, not rcParams' one
        @classmethod
        def bin_path(cls):
            return imageio_ffmpeg.get_ffmpeg_exe()

    return Writer(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p", "-crf", "20"])


# ---------------------------------------------------------------------------------------
# the entry point

def _reference_density(result, first: dict) -> float:
    """ρ0: the case's ``rho0`` parameter, else the lattice value m/dx^d of the fluid
    (particles start on a lattice of spacing dx with m = ρ0 dx^d)."""
    cfg = result.attrs.get("config", {})
    if isinstance(cfg.get("rho0"), (int, float)) and cfg["rho0"] > 0:
        return float(cfg["rho0"])
    m = first["mass"][first["kind"] == 0]
    return float(np.median(m)) / result.attrs["dx"] ** result.dim if len(m) else 1.0


def _wall_spacing(result) -> float:
    """The wall particles' spacing: the wall model's ``wall_spacing`` × dx (dx if unknown)."""
    from .walls import MODELS
    model = MODELS.get(result.attrs.get("config", {}).get("wall"))
    return float(getattr(model, "wall_spacing", 1.0)) * result.attrs["dx"]


def regular_frames(result) -> list[int]:
    """The frames on the run's ``output_interval`` (the first at or past each multiple, and
    the last): a run may add denser frames over a final window for a validation's time
    mean (:meth:`sphsim.case.Setup.output_schedule`), which an animation of every frame
    would show in slow motion."""
    t = np.asarray(result.times, dtype=float)
    every = result.attrs.get("config", {}).get("output_interval")
    if not every or t.size == 0:
        return list(range(t.size))
    k = np.floor(t / float(every) + 1e-9)
    keep = [0] + [i for i in range(1, t.size) if k[i] > k[i - 1]]
    if keep[-1] != t.size - 1:
        keep.append(t.size - 1)
    return keep


def _frame_indices(regular: list[int], frames, every: int) -> list[int]:
    """The result's frame indices to draw: every ``every``-th of ``regular``, or the listed
    positions in it (negative from the end)."""
    n = len(regular)
    if frames is None:
        return regular[::every]
    out = []
    for i in frames:
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool) or not -n <= i < n:
            raise ConfigError(f"frame {i!r} is not a frame index of this result "
                              f"({n} frames: 0 … {n - 1}, or negative from the end)")
        if regular[int(i) % n] not in out:
            out.append(regular[int(i) % n])
    if not out:
        raise ConfigError("--frames lists no frame")
    return out


def _check_options(fmt, out, frames, every, fps, dpi) -> str:
    if fmt is None:   # from the output file's name, else GIF (PNG for a list of frames)
        suffix = Path(out).suffix.lower().lstrip(".") if out is not None else ""
        fmt = suffix if suffix in FORMATS else "png" if frames is not None else "gif"
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format '{fmt}' (known: {', '.join(FORMATS)})")
    if frames is not None and fmt != "png":
        raise ConfigError(f"--frames draws a PNG strip, not a {fmt}: leave out --format")
    if not (isinstance(every, (int, np.integer)) and every >= 1):
        raise ConfigError(f"--every must be a positive integer, got {every!r}")
    if not (isinstance(fps, (int, float)) and fps > 0 and math.isfinite(fps)):
        raise ConfigError(f"--fps must be a positive number, got {fps!r}")
    if dpi is not None and not (isinstance(dpi, (int, float)) and 10 <= dpi <= 1000):
        raise ConfigError(f"dpi must lie in [10, 1000], got {dpi!r}")
    return fmt


def render(result_dir, *, field: str = "speed", out=None, fmt: str | None = None,
           every: int = 1, frames=None, fps: float = 15, slice: str | None = None,
           projection: bool = False, clim: tuple = (None, None), dpi: float | None = None,
           progress=True) -> Path:
    """Render the result in ``result_dir``; returns the path written.

    The frames drawn are those on the run's output interval (:func:`regular_frames`),
    numbered from 0. An animation of every ``every``-th of them (``fmt`` "gif", the
    default, or "mp4"), or with ``frames`` (their numbers, negative from the end, e.g.
    ``[0, n // 2, -1]``) or ``fmt="png"`` (then the first, middle and last) a PNG with
    one panel per frame; ``fmt=None``: the format
    of ``out``'s suffix (.gif, .mp4, .png), else GIF, or PNG when ``frames`` is given. ``field``: a name in
    :data:`sphsim.plotting.FIELDS` or an alias. ``slice`` ("z=0.5") or ``projection`` pick
    the plane of a 3D run (default: the slice through the middle of the fluid in z).
    ``clim = (vmin, vmax)`` fixes either end of the colour range (default: robust, over the
    run). ``out``
    defaults to ``DIR/render/<field>.<fmt>`` or ``DIR/render/<field>_frames.png``. ``dpi``
    defaults to 100 (animations) or 150 (PNG). ``progress``: True, a progress bar on stderr;
    a text stream, on it; False, none.
    """
    from .io import OutputError, open_result
    fmt = _check_options(fmt, out, frames, every, fps, dpi)
    result = open_result(result_dir)
    if result.n_frames == 0:
        raise ConfigError(f"the result in {result.path} has no frames to render")
    fld = pl.get_field(field, result.dim)
    regular = regular_frames(result)
    if fmt == "png" and frames is None:
        frames = [0, len(regular) // 2, -1]
    indices = _frame_indices(regular, frames, every)
    first = result.frame(indices[0])
    dx = float(result.attrs["dx"])
    view = pl.make_view(result.dim, dx, first, slice, projection)
    rho0 = _reference_density(result, first)
    values, extent = pl.scan(result, indices, fld, view, rho0)
    vmin, vmax = _check_clim(clim)
    lo, hi, signed = pl.colour_range(values, fld.signed, vmin, vmax)
    kinds = max(int(first["kind"].max()) + 1, 2)
    mappable = pl.colour_map(fld, lo, hi, signed, kinds)
    out = _output_path(result.path, out, fld.name, fmt)
    fig, axes, cax = pl.make_figure(len(indices) if fmt == "png" else 1, extent,
                                    panel_in=3.2 if fmt == "png" else 4.8,
                                    dpi=dpi or (150 if fmt == "png" else 100))
    where = view.describe()
    label = f"{result.attrs.get('case', '')}{', ' + where if where else ''}\n"
    # GIF: crisp disc edges, far fewer colours for its 256-colour palette, half the size
    panels = [pl.Panel(ax, field=fld, view=view, mappable=mappable,
                       sizes=(dx, _wall_spacing(result)), label=label, ylabel=k == 0,
                       antialiased=fmt != "gif") for k, ax in enumerate(axes)]
    pl.colour_bar(fig, cax, mappable, fld, kinds)
    bar = _Progress(len(indices), f"render {out.name}",
                    sys.stderr if progress is True else progress, bool(progress))
    frame = (lambda k: first if k == 0 else result.frame(indices[k]))
    try:
        if fmt == "png":
            for k, panel in enumerate(panels):
                panel.draw(frame(k), rho0)
                bar.update(k + 1)
            fig.savefig(out, dpi=fig.dpi, format="png")
            return out
        writer = _movie_writer(fmt, fps, mappable.cmap(np.linspace(0, 1, 160)))
        with writer.saving(fig, str(out), fig.dpi):
            for k in range(len(indices)):
                panels[0].draw(frame(k), rho0)
                writer.grab_frame()
                bar.update(k + 1)
    except (OSError, subprocess.CalledProcessError) as exc:   # disk full, ffmpeg failed
        raise OutputError(f"cannot write {out}: {_one_line(exc)}") from None
    return out


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _check_clim(clim) -> tuple:
    try:
        vmin, vmax = clim
    except (TypeError, ValueError):
        raise ConfigError(f"clim must be a pair (vmin, vmax), got {clim!r}") from None
    for name, v in (("--vmin", vmin), ("--vmax", vmax)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ConfigError(f"{name} must be a finite number, got {v!r}")
    return vmin, vmax


def _output_path(result_path: Path, out, field: str, fmt: str) -> Path:
    from .io import OutputError
    if out is None:
        name = f"{field}_frames.png" if fmt == "png" else f"{field}.{fmt}"
        out = result_path / "render" / name
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write {out}: {_one_line(exc)}") from None
    return out


# ---------------------------------------------------------------------------------------
# the command line

def add_parser(subparsers):
    """Add the ``render`` subcommand to ``subparsers``; returns its parser."""
    p = subparsers.add_parser("render", help="draw a run: GIF or MP4 animation, PNG strip",
                              description="Draw a result: an animation of its frames or a "
                                          "PNG strip of chosen frames.")
    p.add_argument("dir", help="the result directory")
    p.add_argument("--field", default="speed",
                   help=f"colour field: {', '.join(pl.FIELDS)} (default speed)")
    p.add_argument("--format", choices=FORMATS, dest="fmt",
                   help="gif (default), mp4 (needs the 'video' extra) or png (a strip)")
    p.add_argument("--every", type=int, default=1, metavar="N",
                   help="animate every N-th frame (default 1)")
    p.add_argument("--frames", metavar="I,J,...",
                   help="a PNG strip of these frames, e.g. 0,10,-1 (default with --format "
                        "png: first, middle, last)")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second (default 15)")
    p.add_argument("--slice", metavar="AXIS=VALUE",
                   help="3D: the particles within dx of a plane, e.g. z=0.5 (default: the "
                        "middle of the fluid in z)")
    p.add_argument("--projection", action="store_true", help="3D: project onto x-y")
    p.add_argument("--vmin", type=float, help="colour range minimum (default: robust)")
    p.add_argument("--vmax", type=float, help="colour range maximum (default: robust)")
    p.add_argument("--dpi", type=float, help="pixels per inch (default 100; png 150)")
    p.add_argument("--out", metavar="FILE",
                   help="output file (default DIR/render/FIELD.gif, FIELD_frames.png)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _parse_frames(text: str | None):
    if text is None:
        return None
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"--frames expects integers separated by commas, got "
                          f"{text!r}") from None


def run_from_args(args) -> int:
    """Run ``sphsim render`` with the parsed ``args``; prints the file written."""
    path = render(args.dir, field=args.field, out=args.out, fmt=args.fmt, every=args.every,
                  frames=_parse_frames(args.frames), fps=args.fps, slice=args.slice,
                  projection=args.projection, clim=(args.vmin, args.vmax), dpi=args.dpi,
                  progress=not args.quiet)
    print(path)
    return 0
