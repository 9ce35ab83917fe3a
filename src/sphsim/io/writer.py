"""Writing a result: :class:`ResultWriter`, and :class:`_Series`, the frames it has written.

:class:`ResultWriter` owns the directory (its lock, creating, overwriting or resuming it,
closing it) and checks each frame it is given; :class:`_Series` keeps the index and the
XDMF grids equal to what is on disk. The order of the writes is what makes a kill safe
(:mod:`sphsim.io`): a frame file is in place before the index that lists it, the index
before the XDMF file, and frame files are deleted only once no index lists them.
"""
from __future__ import annotations

import json
import math
import time as _time
from pathlib import Path

import numpy as np

from .. import __version__
from ..state import ParticleState
from .attrs import _to_json
from .files import (_FRAME_FIELDS, _FRAME_FILE_RE, FRAMES_DIR, RESULT_FILE, XDMF_FILE,
                    OutputError, _atomic_h5, _atomic_text, _DirLock, _frame_name,
                    _fsync_dir, _one_line, _output_files, _piece_name)
from .index import _Index, _read_frame_file
from .xdmf import _xdmf_document, _xdmf_grid


class _Series:
    """The frames of one result: its :class:`_Index` and XDMF grids, as on disk.

    A frame is listed by a flush, the index before the XDMF file (which may then lag the
    index by the frames of one flush, never lead it); a flush that fails to reach the disk is undone in
    memory too. With ``list_every`` > 0 the flush after a frame waits until that many
    seconds of wall time have passed since the last one: the frames in between (their
    files in place, :attr:`pending`) are listed together by the next flush.
    """

    def __init__(self, out_dir: Path, index: _Index, *, durable: bool,
                 list_every: float = 0.0):
        self.out_dir = out_dir
        self.index = index
        self.durable = bool(durable)
        self.list_every = float(list_every)
        self.grids = [_xdmf_grid(i, t, n, index.dim)
                      for i, (t, n) in enumerate(zip(index.times, index.ns))]
        self.listed = len(index.times)   # the frames the index on disk lists
        self._flushed_at = -math.inf

    def __len__(self) -> int:
        return len(self.index.times)

    @property
    def pending(self) -> int:
        """Frames whose files are in place but which the index on disk does not list yet."""
        return max(len(self) - self.listed, 0)

    @property
    def batching(self) -> bool:
        return self.list_every > 0.0

    def append(self, time: float, step: int, n: int) -> int:
        """List the frame whose file is in place as frame ``len(self)`` (now, or with the
        next flush when batching); returns its index."""
        ix = self.index
        i = len(ix.times)
        ix.times.append(time)
        ix.steps.append(step)
        ix.ns.append(n)
        self.grids.append(_xdmf_grid(i, time, n, ix.dim))
        if not self.batching or _time.perf_counter() - self._flushed_at >= self.list_every:
            self.flush()
        return i

    def flush(self) -> None:
        """Write the index and the XDMF file as in memory (listing every pending frame)."""
        if self.durable and self.pending:   # batched frame files: their renames first
            _fsync_dir(self.out_dir / FRAMES_DIR)
        try:
            # one fsync of the directory, after both renames, makes both durable
            self.index.write(self.out_dir, durable=self.durable, sync_dir=False)
            _atomic_text(self.out_dir / XDMF_FILE,
                         _xdmf_document(self.grids, self.index.case), durable=self.durable)
        except BaseException:  # keep memory equal to what is on disk
            self._drop_from(self.listed)
            raise
        self.listed = len(self)
        self._flushed_at = _time.perf_counter()

    def truncate(self, keep: int) -> None:
        """Keep the first ``keep`` frames; delete the files of the others."""
        self._drop_from(keep)
        self.flush()
        self.remove_unlisted_frames()

    def _drop_from(self, i: int) -> None:
        ix = self.index
        del ix.times[i:], ix.steps[i:], ix.ns[i:], self.grids[i:]

    def remove_unlisted_frames(self) -> None:
        """Delete frame files the index does not list and leftover temporary files."""
        n = len(self)
        for p in (self.out_dir / FRAMES_DIR).iterdir():
            m = _FRAME_FILE_RE.match(p.name)
            if m and (m.group(2) or int(m.group(1)) >= n):
                p.unlink(missing_ok=True)
        for name in (RESULT_FILE, XDMF_FILE):
            (self.out_dir / (name + ".tmp")).unlink(missing_ok=True)
        _fsync_dir(self.out_dir / FRAMES_DIR)


def _clear_output(out: Path, existing: list[Path]) -> None:
    """Delete an old run's files; the index first, so no surviving index lists a deleted
    frame."""
    (out / RESULT_FILE).unlink(missing_ok=True)
    _fsync_dir(out)
    for p in existing:
        p.unlink(missing_ok=True)
    _fsync_dir(out / FRAMES_DIR)


def _write_frame_file(path: Path, state: ParticleState, time: float, step: int, *,
                      durable: bool, sync_dir: bool = True) -> None:
    """One frame file, its rows in the particles' original order (``state.extra['id']``)."""
    ids = state.extra.get("id")

    def build(f):
        f.attrs["time"], f.attrs["step"] = time, np.int64(step)
        for name, attr, _ in _FRAME_FIELDS:
            data = getattr(state, attr)
            if ids is not None:   # fluid rows reordered in memory: written in the
                out = np.empty_like(data)   # original order, frame after frame
                out[ids] = data
                data = out
            f.create_dataset(name, data=data)

    _atomic_h5(path, build, durable=durable, sync_dir=sync_dir)


def write_frame_piece(out_dir, i: int, rank: int, fields: dict, ids: np.ndarray, *,
                      durable: bool = True) -> tuple[str, int]:
    """Rank ``rank``'s particles of frame ``i``: ``fields`` (the ParticleState attribute
    names of the frame's six fields, rows in any order) and ``ids``, each row's place in
    the frame. Written under a temporary name, fsynced if ``durable``, renamed; the
    directory is synced when rank 0 joins the frame (:meth:`ResultWriter.join_frame`).
    Returns (file name, rows)."""
    name = _piece_name(i, rank)
    ids = np.asarray(ids, dtype=np.int64)

    def build(f):
        for dataset, attr, _ in _FRAME_FIELDS:
            f.create_dataset(dataset, data=fields[attr])
        f.create_dataset("id", data=ids)

    _atomic_h5(Path(out_dir) / FRAMES_DIR / name, build, durable=durable, sync_dir=False)
    return name, int(ids.shape[0])


def _write_joined_frame(path: Path, pieces: list, dim: int, time: float, step: int, *,
                        durable: bool) -> int:
    """A frame file whose datasets are virtual: the pieces one after another."""
    import h5py
    n = sum(c for _, c in pieces)

    def build(f):
        f.attrs["time"], f.attrs["step"] = time, np.int64(step)
        f.attrs["pieces"] = [name for name, _ in pieces]
        for dataset, _, vector in _FRAME_FIELDS + (("id", "id", False),):
            shape = (dim,) if vector else ()
            dtype = np.int8 if dataset == "kind" else (
                np.int64 if dataset == "id" else np.float64)
            lay = h5py.VirtualLayout(shape=(n,) + shape, dtype=dtype)
            at = 0
            for name, c in pieces:
                if c:
                    lay[at: at + c] = h5py.VirtualSource(name, dataset, shape=(c,) + shape,
                                                         dtype=dtype)
                at += c
            f.create_virtual_dataset(dataset, lay)

    _atomic_h5(path, build, durable=durable)
    return n


def _check_list_every(list_every) -> None:
    if not (isinstance(list_every, (int, float)) and math.isfinite(list_every)
            and list_every >= 0.0):
        raise OutputError(f"list_every must be a number of seconds ≥ 0, got {list_every!r}")


class ResultWriter:
    """Writes a result series to ``out_dir`` (layout and crash safety: :mod:`sphsim.io`).

    Parameters
    ----------
    out_dir : path
        Output directory, created if missing.
    case : str
        Case name.
    dim : int
        2 or 3.
    dx, h : float
        Particle spacing and smoothing length.
    config : dict
        The resolved configuration, stored as JSON (tuples become lists).
    overwrite : bool
        Replace existing output. Without it, a directory that already holds
        ``result.h5``, ``result.xdmf``, ``checkpoint.h5`` or frame files is refused and
        left as it is. With it, all of these go, the checkpoint too: a checkpoint
        from the old run must not restart the new one.
    durable : bool
        fsync every file and directory (default). Each frame then costs a few fsyncs,
        a few ms on a disk. ``False`` keeps the atomic renames, so the result still
        survives the death of the process, but not a power cut or a kernel crash.
    list_every : float
        Seconds of wall time between rewrites of the index (0, the default: after every
        frame). With ``list_every`` > 0 a frame is listed by the first
        :meth:`write_frame` that many seconds after the last rewrite, or by :meth:`sync`,
        :meth:`close` or any other change of the index: a run writing many small frames
        then spends its time on frames, not on rewriting an index of them all (each
        rewrite is O(frames)). A kill loses the listing of the frames since the last
        rewrite, not their files' integrity; :meth:`resume` deletes such files.

    Notes
    -----
    ``close()`` (and leaving a ``with`` block normally) sets ``complete``. Leaving it by
    an exception does not. A run that died also leaves ``complete`` false.
    """

    def __init__(self, out_dir, *, case: str, dim: int, dx: float, h: float, config: dict,
                 overwrite: bool = False, durable: bool = True, list_every: float = 0.0):
        out = Path(out_dir)
        _check_list_every(list_every)
        if dim not in (2, 3):
            raise OutputError(f"dim must be 2 or 3, got {dim!r}")
        config_json = _to_json(config, "config")
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out} exists and is not a directory")
        try:
            (out / FRAMES_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create {out}: {_one_line(exc)}") from None
        self._lock = _DirLock(out)
        try:
            existing = _output_files(out)
            if existing and not overwrite:
                raise OutputError(f"{out} already holds output ({existing[0].name}); "
                                  f"--overwrite (overwrite=True) replaces it, "
                                  f"'sphsim resume' continues it")
            if existing:
                _clear_output(out, existing)
            self._setup(out, _Index(case=str(case), dim=int(dim), dx=float(dx),
                                    h=float(h), config_json=config_json,
                                    version=__version__, times=[], steps=[], ns=[],
                                    complete=False), durable, list_every)
            self._series.flush()
        except BaseException:
            self._lock.release()
            raise

    def _setup(self, out: Path, index: _Index, durable: bool, list_every: float) -> None:
        self.out_dir = out
        self._series = _Series(out, index, durable=durable, list_every=list_every)
        self._closed = False

    @classmethod
    def resume(cls, out_dir, *, durable: bool = True,
               list_every: float = 0.0) -> "ResultWriter":
        """Reopen an existing result to append frames (numbering goes on from n_frames).

        The result becomes incomplete again until :meth:`close`. Frame files the index
        does not list and leftover temporary files are removed, and the XDMF file is
        rebuilt.
        """
        out = Path(out_dir)
        _check_list_every(list_every)
        if not (out / RESULT_FILE).is_file():
            raise OutputError(f"no result to resume in {out} (missing {RESULT_FILE})")
        self = cls.__new__(cls)
        self._lock = _DirLock(out)
        try:
            index = _Index.read(out)
            (out / FRAMES_DIR).mkdir(exist_ok=True)
            for i, (t, s, n) in enumerate(zip(index.times, index.steps, index.ns)):
                _read_frame_file(out / FRAMES_DIR / f"{_frame_name(i)}.h5", dim=index.dim,
                                 time=t, step=s, n=n, data=False)
            index.complete = False
            self._setup(out, index, durable, list_every)
            self._series.flush()
            self._series.remove_unlisted_frames()
        except BaseException:
            self._lock.release()
            raise
        return self

    # -- properties

    @property
    def n_frames(self) -> int:
        """Frames written so far."""
        return len(self._series)

    @property
    def last_step(self) -> int | None:
        """Step of the last frame written, or None."""
        return int(self._series.index.steps[-1]) if self.n_frames else None

    @property
    def dim(self) -> int:
        return self._series.index.dim

    @property
    def closed(self) -> bool:
        return self._closed

    # -- writing

    def _next_frame(self, time, step) -> tuple[float, int]:
        """The next frame's (time, step), checked: writable, finite, steps not going back."""
        self._check_writable()
        time, step = float(time), int(step)
        if not math.isfinite(time):
            raise OutputError(f"frame time {time} is not finite")
        steps = self._series.index.steps
        if steps and step < steps[-1]:
            raise OutputError(f"frame step {step} is before the last frame's step "
                              f"{steps[-1]} (truncate_after_step first)")
        return time, step

    def write_frame(self, state: ParticleState) -> int:
        """Write one frame (``state.time``, ``state.step``); returns its index.

        When this returns, the frame's file is in place and, unless ``durable=False``, on
        disk, and the frame is listed in ``result.h5`` (with ``list_every`` > 0: once
        the index is next rewritten, at the latest by :meth:`sync` or :meth:`close`).
        """
        self._check_writable()
        if state.dim != self.dim:
            raise OutputError(f"frame has dim {state.dim}, result has dim {self.dim}")
        time, step = self._next_frame(state.time, state.step)
        path = self.out_dir / FRAMES_DIR / f"{_frame_name(len(self._series))}.h5"
        _write_frame_file(path, state, time, step, durable=self._series.durable,
                          sync_dir=not self._series.batching)
        return self._series.append(time, step, state.n)

    def join_frame(self, time: float, step: int, pieces: list) -> int:
        """List one frame that the ranks of a distributed run wrote in pieces
        (:func:`write_frame_piece`, ``pieces`` = their (name, rows) in rank order) as frame
        ``n_frames``: a frame file of virtual datasets over the pieces, read by
        :class:`Result` as any other frame (its rows put in place by the pieces' ids).
        Returns its index."""
        time, step = self._next_frame(time, step)
        i = len(self._series)
        frames = self.out_dir / FRAMES_DIR
        for name, _ in pieces:
            if name != Path(name).name or not (frames / name).is_file():
                raise OutputError(f"{frames / name}: frame piece missing")
        n = _write_joined_frame(frames / f"{_frame_name(i)}.h5", list(pieces), self.dim,
                                time, step, durable=self._series.durable)
        return self._series.append(time, step, n)

    def sync(self) -> None:
        """List every frame written so far in ``result.h5`` now (with ``list_every`` > 0,
        before a checkpoint: a resume from it must find every frame before it)."""
        self._check_writable()
        if self._series.pending:
            self._series.flush()

    @property
    def durable(self) -> bool:
        """Whether every file is fsynced (see the constructor)."""
        return self._series.durable

    def truncate_after_step(self, step: int) -> int:
        """Drop the frames with step > ``step`` (resuming from an older checkpoint).

        Returns how many frames were dropped.
        """
        self._check_writable()
        steps = self._series.index.steps
        keep = sum(1 for s in steps if s <= step)  # steps never decrease
        dropped = len(steps) - keep
        if dropped:
            self._series.truncate(keep)
        return dropped

    def mark_complete(self) -> None:
        """Mark the result complete (the run reached its end); no frames may follow."""
        self._check_writable()
        self._series.index.complete = True
        self._series.flush()

    def close(self, *, complete: bool = True, run: dict | None = None) -> None:
        """Finish: record ``run`` (how the run went, see :class:`Result`'s ``attrs``), mark
        complete (unless ``complete=False``) and release the directory. A resumed run's
        record adds its steps and seconds to those of the segments before it."""
        if self._closed:
            return
        try:
            if run is not None:
                self._record_run(run)
            if complete and not self._series.index.complete:
                self.mark_complete()
            if self._series.pending:
                self._series.flush()
        finally:
            self._closed = True
            self._lock.release()

    def _record_run(self, run: dict) -> None:
        index = self._series.index
        run = dict(run)
        if index.run_json:      # an earlier segment of this run (it was resumed)
            before = json.loads(index.run_json)
            for key in ("steps", "particle_steps", "elapsed_s", "stepping_s"):
                run[key] = before.get(key, 0) + run.get(key, 0)
            if run["stepping_s"] > 0:
                run["particle_steps_per_second"] = run["particle_steps"] / run["stepping_s"]
            run["segments"] = before.get("segments", 1) + 1
        index.run_json = _to_json(run, "run")
        self._series.flush()

    def __enter__(self) -> "ResultWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(complete=exc_type is None)

    def __repr__(self) -> str:
        return (f"ResultWriter({str(self.out_dir)!r}, n_frames={self.n_frames}, "
                f"closed={self._closed})")

    def _check_writable(self) -> None:
        if self._closed:
            raise OutputError(f"the writer of {self.out_dir} is closed")
        if self._series.index.complete:
            raise OutputError(f"the result in {self.out_dir} is marked complete")
