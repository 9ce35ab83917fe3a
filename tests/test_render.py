"""``sphsim render``: animations and frame strips of real runs, decoded and checked, and the
pieces they are made of (colour range, slice, marker size, the splat) against exact values.
"""
from __future__ import annotations

import argparse
import io
import math
import sys

import numpy as np
import pytest
from PIL import Image, ImageSequence

from sphsim import plotting as pl
from sphsim.config import ConfigError
from sphsim.io import OutputError, ResultWriter, open_result
from sphsim.render import MP4_HINT, add_parser, render, run_from_args
from sphsim.runner import run_case

VIRIDIS_0 = (68, 1, 84)      # viridis at the bottom of its range, as 8-bit RGB
WALL = (184, 184, 184)       # plotting.WALL_GREY (0.72) as 8-bit RGB


@pytest.fixture(scope="module")
def cavity(tmp_path_factory):
    """A 12 × 12 cavity, 15 steps, a frame every 0.01 s: 7 frames, the fluid at rest in the
    first and moving under the lid in the last."""
    d = tmp_path_factory.mktemp("render") / "cavity"
    run_case("cavity", d, overrides={"nx": 12, "output_interval": 0.01}, steps=15,
             progress=False)
    assert open_result(d).n_frames == 7
    return d


@pytest.fixture(scope="module")
def hydro3d(tmp_path_factory):
    d = tmp_path_factory.mktemp("render") / "hydro3d"
    run_case("hydrostatic3d", d, overrides={"nx": 4, "output_interval": 0.01}, steps=6,
             progress=False)
    return d


def frames_rgb(path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


def colours(img: np.ndarray) -> set:
    return set(map(tuple, img.reshape(-1, 3)))


def near(img: np.ndarray, rgb, tol: int = 6) -> np.ndarray:
    return np.all(np.abs(img.astype(int) - rgb) <= tol, axis=-1)


def test_gif_frames_fixed_colour_range_and_walls(cavity):
    out = render(cavity, progress=False)
    assert out == cavity / "render" / "speed.gif"
    frames = frames_rgb(out)
    assert len(frames) == 7
    first, last = frames[0], frames[-1]
    assert first.shape[0] % 2 == 0 and first.shape[1] % 2 == 0
    # walls in grey in every frame
    assert all(near(f, WALL, 4).sum() > 1000 for f in frames)
    # frame 0: the fluid at rest, all of it the bottom colour of the run's range
    # (the range is the run's, not the frame's: a frame's own range would be degenerate)
    assert near(first, VIRIDIS_0).sum() > 5000
    # the last frame: the lid has set the fluid moving, many colours of the map
    moving = ~near(last, VIRIDIS_0, 40) & ~near(last, WALL, 10) & (last.min(-1) < 230)
    assert moving.sum() > 2000
    assert len(colours(last[moving])) > 20


def test_every_and_out(cavity, tmp_path):
    out = render(cavity, every=3, out=tmp_path / "a.gif", fps=5, progress=False)
    assert len(frames_rgb(out)) == 3          # frames 0, 3, 6 of 7
    with Image.open(out) as im:
        assert im.info["duration"] == 200     # 5 frames a second
        assert im.info.get("loop") == 0


def test_format_from_the_output_name(cavity, tmp_path):
    out = render(cavity, out=tmp_path / "strip.PNG", progress=False)   # frames 0, 3, -1
    assert Image.open(out).format == "PNG"
    out = render(cavity, out=tmp_path / "noext", fmt="png", frames=[1], progress=False)
    assert out == tmp_path / "noext" and Image.open(out).format == "PNG"
    with pytest.raises(OutputError, match="cannot write"):
        render(cavity, out=tmp_path / "noext" / "a.gif", progress=False)   # under a file


def test_denser_final_frames_are_not_drawn():
    # a run written every 0.1 s, and every 0.01 s over its last second (the cavity's
    # validation window), steps of 0.003 s: the animation keeps the 0.1 s pace
    from types import SimpleNamespace
    from sphsim.render import regular_frames
    steps = np.arange(0, 3.0 + 1e-9, 0.003)
    times, k, kf = [0.0], 0, 0
    for t in steps[1:]:
        nk, nkf = math.floor(t / 0.1 + 1e-9), math.floor(t / 0.01 + 1e-9)
        if nk > k or (t >= 2.0 - 1e-9 and nkf > kf):
            times.append(t)
        k, kf = nk, nkf
    res = SimpleNamespace(times=times, attrs={"config": {"output_interval": 0.1}})
    keep = regular_frames(res)
    tk = np.asarray(times)[keep]
    assert len(times) > 120 and len(keep) == 31          # t = 0, 0.1, …, 3.0
    assert np.all(np.abs(np.diff(tk) - 0.1) < 0.0031) and keep[-1] == len(times) - 1


def test_png_strip_of_chosen_frames(cavity):
    out = render(cavity, frames=[0, 3, -1], field="pressure", progress=False)
    assert out == cavity / "render" / "pressure_frames.png"
    img = np.asarray(Image.open(out).convert("RGB"))
    h, w, _ = img.shape
    assert w > 2.5 * h                        # three square panels in a row
    assert len(colours(img)) > 100
    third = w // 3
    panels = [img[:, k * third:(k + 1) * third] for k in range(3)]
    assert all(near(p, WALL, 4).sum() > 1000 for p in panels)


def test_fields_and_progress(cavity, tmp_path, capsys):
    stream = io.StringIO()
    for name in ("u_x", "v", "density", "density_deviation", "kind"):
        render(cavity, field=name, frames=[-1], out=tmp_path / f"{name}.png", dpi=60,
               progress=stream)
    assert (tmp_path / "v.png").is_file()
    text = stream.getvalue()
    assert text.count("1/1 frames in") == 5
    capsys.readouterr()
    render(cavity, field="speed", frames=[-1], out=tmp_path / "q.png", progress=False)
    assert capsys.readouterr().err == ""
    render(cavity, field="speed", frames=[-1], out=tmp_path / "q.png")   # stderr
    assert "render q.png [####################] 1/1 frames in" in capsys.readouterr().err


def test_kind_colours_every_particle(cavity, tmp_path):
    img = np.asarray(Image.open(render(cavity, field="kind", frames=[0],
                                       out=tmp_path / "k.png", dpi=100,
                                       progress=False)).convert("RGB"))
    fluid = tuple(int(pl.KIND_COLOURS[0][k:k + 2], 16) for k in (1, 3, 5))
    assert near(img, fluid, 4).sum() > 5000
    assert near(img, WALL, 4).sum() > 5000


def test_3d_slice_projection_and_default(hydro3d, tmp_path):
    out = render(hydro3d, progress=False)     # the slice through the fluid's middle
    assert len(frames_rgb(out)) == open_result(hydro3d).n_frames
    for kw in ({"projection": True}, {"slice": "x=0.3", "field": "u_z"},
               {"slice": "y=0.4", "field": "pressure"}):
        img = np.asarray(Image.open(render(hydro3d, frames=[-1], out=tmp_path / "s.png",
                                           dpi=72, progress=False, **kw)).convert("RGB"))
        assert near(img, WALL, 4).sum() > 1000 and len(colours(img)) > 50


@pytest.mark.parametrize("kw, words", [
    ({"field": "sped"}, "did you mean 'speed'"),
    ({"field": "u_z"}, "unknown field 'u_z' for a 2D run"),
    ({"slice": "z=0.5"}, "3D runs only"),
    ({"frames": [0, 7]}, "frame 7"),
    ({"frames": [0], "fmt": "gif"}, "PNG strip"),
    ({"fmt": "avi"}, "unknown format"),
    ({"every": 0}, "--every"),
    ({"fps": -1}, "--fps"),
    ({"clim": (2.0, 1.0)}, "below --vmax"),
    ({"clim": (0.0, math.inf)}, "--vmax must be a finite number"),
    ({"clim": 3.0}, "a pair"),
])
def test_bad_input_2d(cavity, kw, words):
    with pytest.raises(ConfigError, match=words):
        render(cavity, progress=False, **kw)


@pytest.mark.parametrize("kw, words", [
    ({"slice": "q=1"}, "AXIS=VALUE"),
    ({"slice": "z=abc"}, "AXIS=VALUE"),
    ({"slice": "z"}, "AXIS=VALUE"),
    ({"slice": "z=100"}, "no particle lies within"),
    ({"slice": "z=0.5", "projection": True}, "not both"),
])
def test_bad_input_3d(hydro3d, kw, words):
    with pytest.raises(ConfigError, match=words):
        render(hydro3d, progress=False, **kw)


def test_empty_result(tmp_path):
    w = ResultWriter(tmp_path / "empty", case="x", dim=2, dx=0.1, h=0.15, config={},
                     durable=False)
    w.close(complete=False)
    with pytest.raises(ConfigError, match="no frames"):
        render(tmp_path / "empty", progress=False)


def test_mp4_without_the_extra(cavity, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)   # import fails
    with pytest.raises(ConfigError) as e:
        render(cavity, fmt="mp4", progress=False)
    assert str(e.value) == MP4_HINT and "video" in str(e.value)


def test_mp4(cavity):
    ffmpeg = pytest.importorskip("imageio_ffmpeg",
                                 reason="MP4 needs the 'video' extra (imageio-ffmpeg)")
    out = render(cavity, fmt="mp4", every=3, progress=False)
    assert out == cavity / "render" / "speed.mp4"
    reader = ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert meta["fps"] == 15.0
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
              for f in reader]
    assert len(frames) == 3
    assert near(frames[0], VIRIDIS_0, 12).sum() > 5000     # lossy: a looser colour match


def test_cli(cavity, capsys):
    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["render", str(cavity), "--field", "pressure", "--frames", "0,-1",
                         "--vmin", "-1", "--vmax", "1", "--quiet"])
    assert run_from_args(args) == 0
    out = cavity / "render" / "pressure_frames.png"
    assert capsys.readouterr().out.strip() == str(out)
    assert out.is_file()
    bad = p.parse_args(["render", str(cavity), "--frames", "0,x"])
    with pytest.raises(ConfigError, match="--frames"):
        run_from_args(bad)


# ---------------------------------------------------------------------------------------
# the pieces

def test_colour_range():
    v = np.arange(101.0)                       # percentiles 1 and 99 are 1 and 99 exactly
    assert pl.colour_range(v, False) == (1.0, 99.0, False)
    assert pl.colour_range(v - 90.0, None) == (-89.0, 89.0, True)    # straddles zero
    assert pl.colour_range(v + 1.0, None) == (2.0, 100.0, False)
    assert pl.colour_range(v, True) == (-99.0, 99.0, True)
    assert pl.colour_range(np.r_[v, np.nan, np.inf], False) == (1.0, 99.0, False)
    assert pl.colour_range(v, False, vmin=-5.0) == (-5.0, 99.0, False)
    assert pl.colour_range(v, False, vmax=50.0) == (1.0, 50.0, False)
    lo, hi, _ = pl.colour_range(np.full(10, 3.0), False)       # constant: a band around it
    assert lo < 3.0 < hi and hi - lo < 0.01


def test_slice_selection_and_order():
    x = np.zeros((7, 3))
    x[:, 2] = [0.0, 0.35, 0.45, 0.5, 0.62, 0.69, 1.0]
    view = pl.View((0, 1), 2, 0.5, 0.2)
    assert list(view.select(x)) == [5, 1, 4, 2, 3]    # within dx = 0.2; the nearest last
    proj = pl.View((0, 1), 2, None, 0.2)
    assert list(proj.select(x[::-1])) == [6, 5, 4, 3, 2, 1, 0]   # the highest z last
    assert pl.parse_slice(" Y = -0.25", 3) == (1, -0.25)


def test_marker_area_is_dx_in_data_units():
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4, 4), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    # 400 px per unit at 100 px per inch: 0.1 across = 40 px = 28.8 pt
    assert pl.marker_area(ax, 0.1) == pytest.approx(28.8 ** 2, rel=1e-12)
    fig.set_dpi(50)                            # points do not depend on the pixel density
    assert pl.marker_area(ax, 0.1) == pytest.approx(28.8 ** 2, rel=1e-12)


def test_splat_discs_exact():
    # one disc of diameter 10 px at (20.3, 17.6): exactly the pixels whose centres lie
    # within 5 px of it (no supersampling)
    img = pl.splat(np.array([[20.3, 17.6]]), np.array([[1.0, 0.0, 0.0]]), np.array([10.0]),
                   (40, 40), (1.0, 1.0, 1.0), supersample=1)
    j, i = np.mgrid[0:40, 0:40]
    inside = (i + 0.5 - 20.3) ** 2 + (j + 0.5 - 17.6) ** 2 <= 25.0
    assert np.array_equal(img[..., 1] == 0.0, inside)
    # a later disc covers an earlier one; a tiny one still takes its own pixel
    img = pl.splat(np.array([[10.0, 10.0], [14.0, 10.0], [30.5, 30.5]]),
                   np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]]),
                   np.array([10.0, 10.0, 0.01]), (40, 40), (1, 1, 1), supersample=1)
    assert tuple(img[10, 12]) == (0, 0, 1.0) and tuple(img[10, 6]) == (1.0, 0, 0)
    assert tuple(img[30, 30]) == (0, 1.0, 0)


def test_splat_nearest_tiles_a_sheared_lattice():
    # particles 3 px apart on a sheared lattice: nearest-particle cells cover every pixel
    # within their reach (0.75 d), each in its nearest particle's colour; discs one
    # spacing across leave gaps between them
    n, d = 20, 3.0
    k, m = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    xy = np.stack([(k + 0.3 * m) * d, m * d], -1).reshape(-1, 2) + 2.0
    rgb = np.random.default_rng(1).random((len(xy), 3))
    img = pl.splat(xy, rgb, np.full(len(xy), d), (64, 80), (1.0, 1.0, 1.0), nearest=True,
                   supersample=1)
    j, i = np.mgrid[0:64, 0:80]
    c = np.stack([i + 0.5, j + 0.5], -1).reshape(-1, 2)
    dist = np.linalg.norm(c[:, None, :] - xy[None, :, :], axis=-1)
    inner = dist.min(1) < 0.74 * d
    index = {tuple(c): k for k, c in enumerate(rgb)}
    painted = np.array([index.get(tuple(c), -1) for c in img.reshape(-1, 3)[inner]])
    assert np.all(painted >= 0)                             # no background, no blend
    d_shown = dist[np.flatnonzero(inner), painted]
    assert np.all(d_shown <= dist.min(1)[inner] + 1e-9)     # the nearest (or a tie)
    holes = pl.splat(xy, rgb, np.full(len(xy), d), (64, 80), (1.0, 1.0, 1.0),
                     supersample=1)
    assert np.any(np.all(holes.reshape(-1, 3)[inner] == 1.0, axis=1))


def lattice_frame(n: int) -> dict:
    g = (np.arange(n) + 0.5) / n
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    return {"position": x, "velocity": np.c_[x[:, 0], 0 * x[:, 0]], "density": np.ones(n * n),
            "pressure": np.zeros(n * n), "mass": np.ones(n * n) / n ** 2,
            "kind": np.zeros(n * n, np.int8), "time": 0.0, "step": 0}


@pytest.mark.parametrize("n, painted", [(12, False), (150, True)])
def test_panel_fills_a_lattice(n, painted):
    """u_x = x on an n × n lattice in a 200 px axes: discs (a scatter) at n = 12, an image of
    nearest-particle cells at n = 150 (22 500 particles, 1.3 px each): no background shows
    between pixel-sized particles, and the colour rises from left to right."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig, (ax,), cax = pl.make_figure(1, (0.0, 1.0, 0.0, 1.0), panel_in=2.0, dpi=100)
    field = pl.FIELDS["u_x"]
    mappable = pl.colour_map(field, 0.0, 1.0, False, 2)
    panel = pl.Panel(ax, field=field, view=pl.View((0, 1), None, None, 1 / n),
                     mappable=mappable, sizes=(1 / n, 1 / n), label="", ylabel=True)
    pl.colour_bar(fig, cax, mappable, field, 2)
    panel.draw(lattice_frame(n), 1.0)
    assert (panel.image is not None and panel.image.get_visible()) == painted
    assert panel.points.get_visible() != painted
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    a = np.asarray(canvas.buffer_rgba())[..., :3]
    box = ax.get_window_extent()
    top, bottom = a.shape[0] - box.y1, a.shape[0] - box.y0
    inner = a[int(top) + 2:int(bottom) - 2, int(box.x0) + 2:int(box.x1) - 2]
    background = np.all(inner == 255, axis=-1).mean()
    # touching discs on a square lattice leave 1 − π/4 = 0.21 of the plane (less shows as
    # pure white: antialiased edges tint some of it); cells leave none
    assert background == 0.0 if painted else 0.05 < background < 0.22
    # the pixel under each particle's centre has the colour of its value (u_x = x); the
    # particles next to the frame of the axes are left out, their pixels are the frame's
    fr = lattice_frame(n)
    px = ax.transData.transform(fr["position"])
    keep = np.all((px > (box.x0 + 3, box.y0 + 3)) & (px < (box.x1 - 3, box.y1 - 3)), axis=1)
    fr["position"], px = fr["position"][keep], px[keep]
    rows = np.clip((a.shape[0] - px[:, 1]).astype(int), 0, a.shape[0] - 1)
    shown = a[rows, px[:, 0].astype(int)].astype(float)
    expected = 255 * mappable.to_rgba(fr["position"][:, 0])[:, :3]
    assert np.abs(shown - expected).max() <= 4.0
