"""The output directory's file names, and how files get there: atomically, durably, by one
writer at a time.

Every file is written under a temporary name (``*.tmp``), closed, fsynced, then renamed
over its final name with ``os.replace`` (atomic on POSIX), and the directory is fsynced:
a final name always holds a complete old file or a complete new one. :class:`_DirLock` is
the advisory lock that keeps a second writer out of a directory.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Callable

import h5py

RESULT_FORMAT = "sphsim-result-1"
CHECKPOINT_FORMAT = "sphsim-checkpoint-1"

RESULT_FILE = "result.h5"
XDMF_FILE = "result.xdmf"
FRAMES_DIR = "frames"
CHECKPOINT_FILE = "checkpoint.h5"
LOCK_FILE = ".sphsim.lock"

# (dataset in a frame file, ParticleState attribute, per-particle shape is (N, d))
_FRAME_FIELDS = (("position", "x", True), ("velocity", "u", True),
                 ("density", "rho", False), ("pressure", "p", False),
                 ("mass", "m", False), ("kind", "kind", False))
# a frame file, or one rank's piece of a frame (NNNNNN.rRRRRR.h5) and their temporaries
_FRAME_FILE_RE = re.compile(r"^(\d{6,})(?:\.r\d{5,})?\.h5(\.tmp)?$")


class OutputError(Exception):
    """A problem with output or checkpoint files; the message is one line."""



def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _frame_name(i: int) -> str:
    return f"{i:06d}"


def _piece_name(i: int, rank: int) -> str:
    """The file of rank ``rank``'s particles of frame ``i`` (a run over MPI ranks)."""
    return f"{_frame_name(i)}.r{rank:05d}.h5"



def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    # makes the renames in `path` durable; not possible everywhere (Windows): then skip
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _replace_atomically(tmp: Path, path: Path, *, durable: bool = True,
                         sync_dir: bool = True) -> None:
    # rename alone survives the death of the process; fsync makes it survive power loss
    if durable:
        _fsync_file(tmp)
    os.replace(tmp, path)
    if durable and sync_dir:
        _fsync_dir(path.parent)


def _atomic_h5(path: Path, build: Callable[[h5py.File], None], *, durable: bool = True,
               sync_dir: bool = True, **file_kw) -> None:
    """Write an HDF5 file with ``build(f)`` under a temporary name, then rename it."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with h5py.File(tmp, "w", **file_kw) as f:
            build(f)
        _replace_atomically(tmp, path, durable=durable, sync_dir=sync_dir)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {_one_line(exc)}") from None
        raise


def _atomic_text(path: Path, text: str, *, durable: bool = True) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        _replace_atomically(tmp, path, durable=durable)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {_one_line(exc)}") from None



class _DirLock:
    """An advisory flock on ``DIR/.sphsim.lock``, released by the kernel if we die."""

    def __init__(self, out_dir: Path):
        self.fd = None
        try:
            import fcntl
        except ImportError:  # no flock (Windows): one writer is then up to the user
            return
        try:
            fd = os.open(out_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"cannot write in {out_dir}: {_one_line(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{out_dir} is being written by another writer") from None
        except OSError:  # a filesystem without locks: go on unlocked
            pass
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None




def _output_files(out_dir: Path) -> list[Path]:
    """The files of ours in ``out_dir`` (what ``overwrite`` replaces)."""
    found = [out_dir / n for n in (RESULT_FILE, XDMF_FILE, CHECKPOINT_FILE)
             if (out_dir / n).exists()]
    found += [p for p in out_dir.glob("*.tmp")
              if p.name in (RESULT_FILE + ".tmp", XDMF_FILE + ".tmp",
                            CHECKPOINT_FILE + ".tmp")]
    frames = out_dir / FRAMES_DIR
    if frames.is_dir():
        found += sorted(p for p in frames.iterdir() if _FRAME_FILE_RE.match(p.name))
    return found

