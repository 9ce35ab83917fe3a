"""Result files (HDF5 + XDMF), crash safety under SIGKILL, and checkpoints."""
from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
import zlib
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

import sphsim
from sphsim.io import (CHECKPOINT_FORMAT, RESULT_FORMAT, OutputError, ResultWriter,
                       open_result, read_checkpoint, write_checkpoint, write_frame_piece)
from sphsim.state import Kind, ParticleState

SRC = str(Path(sphsim.__file__).resolve().parents[1])


def make_state(i: int, *, n: int = 12, dim: int = 2, n_wall: int = 3) -> ParticleState:
    """A state whose every value is a known function of the frame index ``i``."""
    k = np.arange(n, dtype=np.float64)
    x = np.stack([k + 0.25 * j + i for j in range(dim)], axis=1)
    kind = np.r_[np.full(n - n_wall, Kind.FLUID), np.full(n_wall, Kind.WALL)]
    return ParticleState(x=x, u=-x, m=1.0 + k, rho=1000.0 + i + k, p=i * k, kind=kind,
                         time=0.125 * i, step=10 * i)


def assert_frame_is(fr: dict, i: int, *, n: int = 12, dim: int = 2) -> None:
    s = make_state(i, n=n, dim=dim)
    assert fr["time"] == s.time and fr["step"] == s.step
    for name, attr in (("position", "x"), ("velocity", "u"), ("density", "rho"),
                       ("pressure", "p"), ("mass", "m"), ("kind", "kind")):
        ref = getattr(s, attr)
        assert fr[name].dtype == ref.dtype and fr[name].shape == ref.shape, name
        np.testing.assert_array_equal(fr[name], ref, err_msg=name)


def write_series(out, n_frames: int, *, dim: int = 2, config=None, **kw) -> None:
    with ResultWriter(out, case="demo", dim=dim, dx=0.1, h=0.13,
                      config=config if config is not None else {"nu": 0.01}, **kw) as w:
        for i in range(n_frames):
            assert w.write_frame(make_state(i, dim=dim)) == i


def tree_digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------------- results

@pytest.mark.parametrize("dim", [2, 3])
def test_frames_and_attributes_round_trip(tmp_path, dim):
    config = {"gravity": (0.0, -9.81), "n": np.int64(40), "c0": np.float32(10.0),
              "name": "cavity", "nested": {"flag": True, "none": None}}
    write_series(tmp_path, 5, dim=dim, config=config)
    r = open_result(tmp_path, check_frames=True)
    assert r.n_frames == len(r) == 5 and r.complete
    assert r.attrs["case"] == "demo" and r.attrs["dim"] == dim
    assert r.attrs["dx"] == 0.1 and r.attrs["h"] == 0.13
    assert r.attrs["format"] == RESULT_FORMAT
    assert r.attrs["sphsim_version"] == sphsim.__version__
    assert r.attrs["config"] == {"gravity": [0.0, -9.81], "n": 40, "c0": 10.0,
                                 "name": "cavity", "nested": {"flag": True, "none": None}}
    np.testing.assert_array_equal(r.times, 0.125 * np.arange(5))
    np.testing.assert_array_equal(r.steps, 10 * np.arange(5))
    for i in range(5):
        assert_frame_is(r.frame(i), i, dim=dim)
    assert_frame_is(r.frame(-1), 4, dim=dim)
    with pytest.raises(IndexError):
        r.frame(5)
    s = r.state(2)
    np.testing.assert_array_equal(s.x, make_state(2, dim=dim).x)
    assert s.n_fluid == 9 and s.step == 20


def test_layout_seen_by_h5py(tmp_path):
    write_series(tmp_path, 4)
    with h5py.File(tmp_path / "result.h5", "r") as f:
        a = f.attrs
        assert a["case"] == "demo" and a["dim"] == 2 and a["n_frames"] == 4
        assert a["format"] == RESULT_FORMAT and bool(a["complete"]) is True
        assert json.loads(a["config"]) == {"nu": 0.01}
        assert list(f["frames"]) == ["000000", "000001", "000002", "000003"]
        link = f["frames"].get("000003", getlink=True)
        assert isinstance(link, h5py.ExternalLink)
        assert link.filename == "frames/000003.h5" and link.path == "/"
        g = f["frames"]["000003"]
        assert g.attrs["time"] == 0.375 and g.attrs["step"] == 30
        for name, dtype, shape in (("position", np.float64, (12, 2)),
                                   ("velocity", np.float64, (12, 2)),
                                   ("density", np.float64, (12,)),
                                   ("pressure", np.float64, (12,)),
                                   ("mass", np.float64, (12,)),
                                   ("kind", np.int8, (12,))):
            assert g[name].dtype == dtype and g[name].shape == shape, name
        np.testing.assert_array_equal(f["frames/000003/position"][...], make_state(3).x)
    # the index holds links and numbers only: small whatever the frames hold
    assert (tmp_path / "result.h5").stat().st_size < 20_000


def test_external_links_resolve_from_another_cwd(tmp_path, monkeypatch):
    run = tmp_path / "run"
    write_series(run, 4)
    moved = tmp_path / "moved" / "run"
    moved.parent.mkdir()
    run.rename(moved)  # relative links: the directory can move
    decoy = tmp_path / "elsewhere"
    (decoy / "frames").mkdir(parents=True)
    with h5py.File(decoy / "frames" / "000003.h5", "w") as f:  # must NOT be picked up
        f.attrs["time"] = -1.0
        f["position"] = np.zeros((12, 2))
    monkeypatch.chdir(decoy)
    with h5py.File(moved / "result.h5", "r") as f:
        assert f["frames"]["000003"].attrs["time"] == 0.375
        np.testing.assert_array_equal(f["frames/000003/position"][...], make_state(3).x)
    r = open_result(os.path.relpath(moved, decoy), check_frames=True)
    assert_frame_is(r.frame(3), 3)


def xdmf_references(out: Path) -> tuple[ET.Element, list[tuple[ET.Element, str, str]]]:
    """The parsed XDMF file and its (DataItem, frame file, dataset) references."""
    root = ET.parse(out / "result.xdmf").getroot()
    items = []
    for item in root.iter("DataItem"):
        file, dataset = item.text.strip().split(":")
        items.append((item, file, dataset))
    return root, items


@pytest.mark.parametrize("dim", [2, 3])
def test_xdmf_parses_and_references_existing_datasets(tmp_path, dim):
    write_series(tmp_path, 3, dim=dim)
    root, items = xdmf_references(tmp_path)
    collection = root.find("Domain/Grid")
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == [0.0, 0.125, 0.25]
    for g in grids:
        assert g.find("Topology").get("TopologyType") == "Polyvertex"
        assert g.find("Geometry").get("GeometryType") == ("XY" if dim == 2 else "XYZ")
        kinds = {a.get("Name"): a.get("AttributeType") for a in g.findall("Attribute")}
        assert kinds == {"velocity": "Vector", "density": "Scalar", "pressure": "Scalar",
                         "mass": "Scalar", "kind": "Scalar"}
    assert len(items) == 3 * 6
    for item, file, dataset in items:
        with h5py.File(tmp_path / file, "r") as f:  # paths are relative to the .xdmf
            ds = f[dataset]
            dims = tuple(int(d) for d in item.get("Dimensions").split())
            assert ds.shape == dims
            assert ds.dtype.itemsize == int(item.get("Precision"))
            assert (ds.dtype.kind == "f") == (item.get("NumberType") == "Float")


def test_refuses_existing_output_and_leaves_it_untouched(tmp_path):
    write_series(tmp_path, 3)
    write_checkpoint(tmp_path, make_state(2), meta={"k": 1})
    before = tree_digest(tmp_path)
    with pytest.raises(OutputError, match="already holds output") as err:
        ResultWriter(tmp_path, case="other", dim=2, dx=0.1, h=0.13, config={})
    assert "\n" not in str(err.value)
    assert tree_digest(tmp_path) == before
    assert open_result(tmp_path, check_frames=True).n_frames == 3
    # frame files without an index are refused too
    (tmp_path / "result.h5").unlink()
    with pytest.raises(OutputError, match="already holds output"):
        ResultWriter(tmp_path, case="other", dim=2, dx=0.1, h=0.13, config={})
    assert (tmp_path / "frames" / "000002.h5").exists()


def test_overwrite_replaces_everything(tmp_path):
    write_series(tmp_path, 5)
    write_checkpoint(tmp_path, make_state(4), meta={})
    (tmp_path / "notes.txt").write_text("mine")
    with ResultWriter(tmp_path, case="new", dim=3, dx=0.2, h=0.3, config={},
                      overwrite=True) as w:
        w.write_frame(make_state(0, dim=3))
    r = open_result(tmp_path, check_frames=True)
    assert r.attrs["case"] == "new" and r.n_frames == 1 and r.dim == 3
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["000000.h5"]
    assert not (tmp_path / "checkpoint.h5").exists()  # a stale restart point goes too
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.skipif(os.name != "posix", reason="flock is POSIX")
def test_one_writer_at_a_time(tmp_path):
    w = ResultWriter(tmp_path, case="demo", dim=2, dx=0.1, h=0.13, config={})
    with pytest.raises(OutputError, match="another writer"):
        ResultWriter.resume(tmp_path)
    w.close()
    ResultWriter.resume(tmp_path).close()


def test_complete_flag_and_exceptions(tmp_path):
    w = ResultWriter(tmp_path, case="demo", dim=2, dx=0.1, h=0.13, config={})
    w.write_frame(make_state(0))
    assert not open_result(tmp_path).complete  # a running (or killed) run
    with pytest.raises(OutputError, match="dim"):
        w.write_frame(make_state(1, dim=3))
    w.write_frame(make_state(1))
    with pytest.raises(OutputError, match="before the last"):
        w.write_frame(ParticleState.block(np.zeros((2, 2)), m=1.0, rho=1.0))  # step 0 < 10
    w.close()
    assert open_result(tmp_path).complete
    with pytest.raises(OutputError, match="closed"):
        w.write_frame(make_state(2))
    out = tmp_path / "failed"
    with pytest.raises(RuntimeError):
        with ResultWriter(out, case="demo", dim=2, dx=0.1, h=0.13, config={}) as w:
            w.write_frame(make_state(0))
            raise RuntimeError("blew up")
    r = open_result(out)
    assert not r.complete and r.n_frames == 1


def test_config_must_be_json_data(tmp_path):
    with pytest.raises(OutputError, match=r"config\['f'\]"):
        ResultWriter(tmp_path, case="demo", dim=2, dx=0.1, h=0.13, config={"f": object()})


def test_resume_appends_and_truncate_drops(tmp_path):
    write_series(tmp_path, 6)
    w = ResultWriter.resume(tmp_path)
    assert w.n_frames == 6 and not open_result(tmp_path).complete
    assert w.truncate_after_step(35) == 2  # keeps steps 0, 10, 20, 30
    assert w.n_frames == 4
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        f"{i:06d}.h5" for i in range(4)]
    assert w.write_frame(make_state(4)) == 4
    assert w.write_frame(make_state(5)) == 5
    assert w.truncate_after_step(100) == 0
    w.close()
    r = open_result(tmp_path, check_frames=True)
    assert r.complete and r.n_frames == 6
    for i in range(6):
        assert_frame_is(r.frame(i), i)
    _, items = xdmf_references(tmp_path)
    assert len(items) == 6 * 6
    with pytest.raises(OutputError, match="no result to resume"):
        ResultWriter.resume(tmp_path / "nothing")


def test_resume_cleans_leftovers(tmp_path):
    write_series(tmp_path, 2)
    (tmp_path / "frames" / "000002.h5").write_bytes(b"written, never listed")
    (tmp_path / "frames" / "000003.h5.tmp").write_bytes(b"half")
    (tmp_path / "result.h5.tmp").write_bytes(b"half")
    w = ResultWriter.resume(tmp_path)
    assert not (tmp_path / "frames" / "000003.h5.tmp").exists()
    assert not (tmp_path / "result.h5.tmp").exists()
    assert w.write_frame(make_state(2)) == 2
    w.close()
    assert_frame_is(open_result(tmp_path, check_frames=True).frame(2), 2)


def write_pieces(w: ResultWriter, i: int, ranks: int, *, seed: int = 0) -> None:
    """Frame ``i`` of make_state as ``ranks`` ranks write it: each its own rows, in a
    shuffled order, with their places in the frame as ids; then the join."""
    s = make_state(i)
    order = np.random.default_rng(seed + i).permutation(s.n)
    pieces = []
    for r, rows in enumerate(np.array_split(order, ranks)):
        fields = {k: getattr(s, k)[rows] for k in ("x", "u", "m", "rho", "p", "kind")}
        pieces.append(write_frame_piece(w.out_dir, i, r, fields, rows,
                                        durable=w.durable))
    assert w.join_frame(s.time, s.step, pieces) == i


def test_frames_joined_from_rank_pieces_read_as_one_writer_wrote_them(tmp_path,
                                                                       monkeypatch):
    """A run over MPI ranks writes a frame as a file a rank (its rows in its own order, and
    their places in the frame) joined by virtual datasets: the reader returns the frame
    in its order, as write_frame would have written it, from any working directory."""
    out = tmp_path / "out"
    with ResultWriter(out, case="demo", dim=2, dx=0.1, h=0.13, config={}) as w:
        w.write_frame(make_state(0))                  # one process, then 3 ranks, then 2
        write_pieces(w, 1, 3)
        write_pieces(w, 2, 2)
        write_pieces(w, 3, 1)
    moved = tmp_path / "moved"
    out.rename(moved)
    monkeypatch.chdir(tmp_path.parent)
    r = open_result(moved, check_frames=True)
    assert r.n_frames == 4
    for i in range(4):
        assert_frame_is(r.frame(i), i)
    assert sorted(p.name for p in (moved / "frames").glob("000002.*")) == [
        "000002.h5", "000002.r00000.h5", "000002.r00001.h5"]
    with h5py.File(moved / "result.h5") as f:   # through the links, as ParaView reads it
        assert f["frames/000001/position"].is_virtual
        assert sorted(f["frames/000001/id"][()]) == list(range(12))


def test_a_missing_or_stray_piece(tmp_path):
    """A virtual dataset reads a missing source as zeros: the reader refuses the frame
    instead; resuming drops the pieces of frames the index does not list, and overwrite
    removes every piece."""
    out = tmp_path / "out"
    with ResultWriter(out, case="demo", dim=2, dx=0.1, h=0.13, config={}) as w:
        write_pieces(w, 0, 2)
        write_pieces(w, 1, 2)
        with pytest.raises(OutputError, match="frame piece missing"):
            w.join_frame(1.0, 99, [("000002.r00000.h5", 4)])
        write_frame_piece(out, 2, 0, {k: getattr(make_state(2), k) for k in
                                      ("x", "u", "m", "rho", "p", "kind")}, np.arange(12))
    assert (out / "frames" / "000002.r00000.h5").exists()     # written, never joined
    ResultWriter.resume(out).close()
    assert not (out / "frames" / "000002.r00000.h5").exists()
    (out / "frames" / "000001.r00001.h5").unlink()
    r = open_result(out)
    assert_frame_is(r.frame(0), 0)
    with pytest.raises(OutputError, match=r"000001\.r00001\.h5: frame piece missing"):
        r.frame(1)
    with pytest.raises(OutputError, match="frame piece missing"):
        open_result(out, check_frames=True)
    ResultWriter(out, case="demo", dim=2, dx=0.1, h=0.13, config={}, overwrite=True).close()
    assert list((out / "frames").iterdir()) == []


def test_damaged_results_raise_one_line_errors(tmp_path):
    def expect(out, match, **kw):
        with pytest.raises(OutputError, match=match) as err:
            open_result(out, **kw)
        assert "\n" not in str(err.value)

    expect(tmp_path / "missing", "no result")
    (tmp_path / "empty").mkdir()
    expect(tmp_path / "empty", "no result")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "result.h5").write_bytes(os.urandom(4096))
    expect(garbage, "not a readable HDF5 file")

    out = tmp_path / "ok"
    write_series(out, 3)
    (out / "frames" / "000001.h5").unlink()
    expect(out, "frame file missing")

    out = tmp_path / "shape"
    write_series(out, 3)
    with h5py.File(out / "frames" / "000001.h5", "a") as f:
        del f["density"]
        f["density"] = np.zeros(5)
    expect(out, "shape", check_frames=True)
    r = open_result(out)  # only the index is read...
    with pytest.raises(OutputError, match="shape"):
        r.frame(1)  # ... the frame is checked when it is read

    out = tmp_path / "index"
    write_series(out, 3)
    with h5py.File(out / "result.h5", "a") as f:
        f.attrs["n_frames"] = 7
    expect(out, "expected 7")
    with h5py.File(out / "result.h5", "a") as f:
        f.attrs["n_frames"] = 3
        f.attrs["dim"] = 4
    expect(out, "dim 4")
    with h5py.File(out / "result.h5", "a") as f:
        f.attrs["dim"] = 2
        del f["frames/000002"]
        f["frames"]["000002"] = h5py.ExternalLink("/etc/passwd", "/")
    expect(out, "not a link to")

    out = tmp_path / "time"
    write_series(out, 3)
    with h5py.File(out / "frames" / "000002.h5", "a") as f:
        f.attrs["time"] = 99.0
    expect(out, "differ from the index", check_frames=True)


def test_batched_listing(tmp_path):
    """``list_every`` > 0: frames are listed by the first write that long after the last
    rewrite, by sync() and by close(); the files are in place at once."""
    w = ResultWriter(tmp_path, case="demo", dim=2, dx=0.1, h=0.13, config={},
                     list_every=3600.0)
    for i in range(3):
        assert w.write_frame(make_state(i)) == i
    assert w.n_frames == 3 and open_result(tmp_path).n_frames == 0
    assert all((tmp_path / "frames" / f"{i:06d}.h5").is_file() for i in range(3))
    w.sync()
    r = open_result(tmp_path, check_frames=True)
    assert r.n_frames == 3 and not r.complete
    _, items = xdmf_references(tmp_path)
    assert len(items) // 6 == 3
    w.write_frame(make_state(3))
    w.close()
    r = open_result(tmp_path, check_frames=True)
    assert r.n_frames == 4 and r.complete
    for i in range(4):
        assert_frame_is(r.frame(i), i)

    out = tmp_path / "timed"
    w = ResultWriter(out, case="demo", dim=2, dx=0.1, h=0.13, config={}, list_every=0.2)
    w.write_frame(make_state(0))
    time.sleep(0.25)
    w.write_frame(make_state(1))                 # 0.25 s after the last rewrite: listed
    assert open_result(out).n_frames == 2
    w.write_frame(make_state(2))                 # at once after it: not yet
    assert open_result(out).n_frames == 2
    with pytest.raises(RuntimeError):            # an exception still lists what was written
        with w:
            raise RuntimeError("blew up")
    r = open_result(out, check_frames=True)
    assert r.n_frames == 3 and not r.complete
    with pytest.raises(OutputError, match="list_every"):
        ResultWriter(tmp_path / "bad", case="demo", dim=2, dx=0.1, h=0.13, config={},
                     list_every=-1.0)
    assert not (tmp_path / "bad").exists()


# --------------------------------------------------------------------------- crash safety

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from sphsim.io import ResultWriter, write_checkpoint
    from sphsim.state import Kind, ParticleState

    def make_state(i, n=12, dim=2, n_wall=3):
        k = np.arange(n, dtype=np.float64)
        x = np.stack([k + 0.25 * j + i for j in range(dim)], axis=1)
        kind = np.r_[np.full(n - n_wall, Kind.FLUID), np.full(n_wall, Kind.WALL)]
        return ParticleState(x=x, u=-x, m=1.0 + k, rho=1000.0 + i + k, p=i * k, kind=kind,
                             time=0.125 * i, step=10 * i)

    out, fresh, every = sys.argv[1], sys.argv[2] == "fresh", float(sys.argv[3])
    if fresh:
        w = ResultWriter(out, case="crash", dim=2, dx=0.1, h=0.13, config={"k": 1},
                         list_every=every)
    else:
        w = ResultWriter.resume(out, list_every=every)
    print("ready", flush=True)
    i = w.n_frames
    while True:
        assert w.write_frame(make_state(i)) == i
        print("frame", i, flush=True)
        if i % 3 == 0:
            w.sync()     # as a run does before each checkpoint
            write_checkpoint(out, make_state(i), meta={"frame": i})
            print("checkpoint", i, flush=True)
        i += 1
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL (POSIX)")
@pytest.mark.parametrize("every", [0.0, 0.05])
def test_sigkill_at_random_moments_loses_nothing_reported(tmp_path, every):
    """With ``list_every`` = 0 every reported frame is listed after a kill; with listing
    batched (0.05 s), every frame up to the last reported checkpoint is."""
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    rng = random.Random(1234)
    frames_reported, checkpoint_reported, n_before = -1, -1, 0
    for kill in range(6):
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(out), "fresh" if kill == 0 else "resume",
             str(every)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        assert child.stdout.readline() == "ready\n", child.stderr.read()
        time.sleep(rng.uniform(0.02, 0.35))
        child.send_signal(signal.SIGKILL)
        lines = child.stdout.read().split()
        child.wait()
        assert child.returncode == -signal.SIGKILL, child.stderr.read()
        child.stdout.close()
        child.stderr.close()
        for word, value in zip(lines[::2], lines[1::2]):
            if word == "frame":
                frames_reported = max(frames_reported, int(value))
            elif word == "checkpoint":
                checkpoint_reported = max(checkpoint_reported, int(value))

        # plain h5py opens the index, through the links, after any kill
        with h5py.File(out / "result.h5", "r") as f:
            n = int(f.attrs["n_frames"])
            assert len(f["frames"]) == n
            if n:
                last = f["frames"][f"{n - 1:06d}"]
                assert last.attrs["step"] == 10 * (n - 1)
        r = open_result(out, check_frames=True)
        # every reported frame is there (batched: every one up to the last checkpoint),
        # plus at most one written but not yet reported
        surely = frames_reported if every == 0 else checkpoint_reported
        assert max(n_before, surely + 1) <= r.n_frames
        assert r.n_frames <= max(n_before, frames_reported + 1) + 1
        n_before = r.n_frames
        assert not r.complete
        for i in range(r.n_frames):
            assert_frame_is(r.frame(i), i)
        _, items = xdmf_references(out)  # parses; may lag the index by one rewrite
        low = r.n_frames - 1 if every == 0 else min(r.n_frames - 1, surely + 1)
        assert low <= len(items) // 6 <= r.n_frames
        for _, file, _ in items:
            assert (out / file).is_file()
        if checkpoint_reported >= 0:
            state, meta, _ = read_checkpoint(out)
            assert meta["frame"] >= checkpoint_reported
            assert state.step == 10 * meta["frame"]
            np.testing.assert_array_equal(state.x, make_state(meta["frame"]).x)
    assert frames_reported >= 2  # the kills did land while frames were being written


# --------------------------------------------------------------------------- checkpoints

def checkpoint_state() -> ParticleState:
    rng = np.random.default_rng(7)
    n, d = 50, 3
    kind = np.r_[np.zeros(40), np.ones(10)].astype(np.int8)
    s = ParticleState(x=rng.random((n, d)), u=rng.normal(size=(n, d)),
                      m=rng.random(n) + 0.5, rho=1000 + rng.normal(size=n),
                      p=rng.normal(size=n), kind=kind, time=1.0 / 3.0, step=12345)
    s.u[0, 0] = -0.0
    s.p[1] = 5e-324  # subnormal
    s.extra["drho_dt"] = rng.normal(size=n)
    s.extra["flags"] = rng.random(n) > 0.5
    s.extra["nan_payload"] = np.array([np.nan, np.inf, -np.inf, 1.0])
    return s


def test_checkpoint_round_trip_is_bit_for_bit(tmp_path):
    s = checkpoint_state()
    arrays = {"a_prev": np.random.default_rng(1).normal(size=(50, 3)),
              "ids": np.arange(50, dtype=np.int32), "f32": np.float32([1.5, 2.25]),
              "scalar": np.float64(2.0) ** 0.5, "empty": np.zeros((0, 3))}
    meta = {"case": "cavity", "config": {"g": (0.0, -9.81)}, "next_output": np.float64(0.2)}
    path = write_checkpoint(tmp_path, s, meta=meta, arrays=arrays)
    assert path == tmp_path / "checkpoint.h5"
    assert not (tmp_path / "checkpoint.h5.tmp").exists()
    r, meta_r, arrays_r = read_checkpoint(tmp_path)
    for k in ("x", "u", "m", "rho", "p", "kind"):
        a, b = getattr(s, k), getattr(r, k)
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes(), k
    assert r.time == s.time and type(r.time) is float
    assert r.step == s.step and type(r.step) is int
    assert set(r.extra) == set(s.extra)
    for k, v in s.extra.items():
        assert r.extra[k].dtype == v.dtype and r.extra[k].tobytes() == v.tobytes(), k
    assert set(arrays_r) == set(arrays)
    for k, v in arrays.items():
        v = np.asarray(v)
        assert arrays_r[k].dtype == v.dtype and arrays_r[k].shape == v.shape, k
        assert arrays_r[k].tobytes() == v.tobytes(), k
    assert meta_r == {"case": "cavity", "config": {"g": [0.0, -9.81]}, "next_output": 0.2}
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == CHECKPOINT_FORMAT
    # a second checkpoint replaces the first
    s.step += 1
    write_checkpoint(tmp_path, s, meta={})
    assert read_checkpoint(tmp_path)[0].step == 12346


def _damage_truncate(p: Path):
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _damage_garbage(p: Path):
    p.write_bytes(np.random.default_rng(0).bytes(p.stat().st_size))


def _damage_missing_dataset(p: Path):
    with h5py.File(p, "a") as f:
        del f["state/rho"]


def _damage_wrong_shape(p: Path):
    with h5py.File(p, "a") as f:
        crc = f["state/m"].attrs["crc32"]
        del f["state/m"]
        f["state/m"] = np.ones(51)
        f["state/m"].attrs["crc32"] = crc


def _damage_wrong_dtype(p: Path):
    with h5py.File(p, "a") as f:
        x = f["state/x"][()]
        del f["state/x"]
        f["state/x"] = x.astype(np.float32)


def _damage_flipped_byte(p: Path):
    with h5py.File(p, "r") as f:
        offset = f["state/x"].id.get_offset()
    data = bytearray(p.read_bytes())
    data[offset + 100] ^= 0x10
    p.write_bytes(bytes(data))


def _damage_nan(p: Path):
    with h5py.File(p, "a") as f:
        x = f["state/x"][()]
        x[3, 1] = np.nan
        f["state/x"][...] = x
        f["state/x"].attrs["crc32"] = np.int64(zlib.crc32(x.data))  # a "valid" NaN


def _damage_meta(p: Path):
    with h5py.File(p, "a") as f:
        f.attrs["meta"] = "{not json"


def _damage_dim(p: Path):
    with h5py.File(p, "a") as f:
        f.attrs["dim"] = 4


@pytest.mark.parametrize("damage, match", [
    (_damage_truncate, "not a readable HDF5 file|damaged"),
    (_damage_garbage, "not a readable HDF5 file"),
    (_damage_missing_dataset, "missing dataset 'rho'"),
    (_damage_wrong_shape, "shape"),
    (_damage_wrong_dtype, "dtype"),
    (_damage_flipped_byte, "checksum"),
    (_damage_nan, "non-finite"),
    (_damage_meta, "JSON"),
    (_damage_dim, "dim"),
])
def test_damaged_checkpoint_raises_one_line_error(tmp_path, damage, match):
    write_checkpoint(tmp_path, checkpoint_state(), meta={"a": 1})
    damage(tmp_path / "checkpoint.h5")
    with pytest.raises(OutputError, match=match) as err:
        read_checkpoint(tmp_path)
    assert "\n" not in str(err.value)


def test_checkpoint_missing_and_refused_values(tmp_path):
    with pytest.raises(OutputError, match="no checkpoint"):
        read_checkpoint(tmp_path)
    s = checkpoint_state()
    write_checkpoint(tmp_path, s, meta={})
    before = (tmp_path / "checkpoint.h5").read_bytes()
    bad = s.copy()
    bad.rho[0] = np.nan
    with pytest.raises(OutputError, match="non-finite"):
        write_checkpoint(tmp_path, bad, meta={})
    with pytest.raises(OutputError, match="not a valid array name"):
        write_checkpoint(tmp_path, s, meta={}, arrays={"a/b": np.zeros(2)})
    with pytest.raises(OutputError, match="not numeric"):
        write_checkpoint(tmp_path, s, meta={}, arrays={"o": np.array(["x"], dtype=object)})
    with pytest.raises(OutputError, match="meta"):
        write_checkpoint(tmp_path, s, meta={"f": object()})
    assert (tmp_path / "checkpoint.h5").read_bytes() == before  # refusals touch nothing
