"""Result output (HDF5 + XDMF for ParaView), its reader, and checkpoints.

The modules: :mod:`~sphsim.io.files` (file names, atomic writes, the lock),
:mod:`~sphsim.io.attrs` (checked attributes and datasets), :mod:`~sphsim.io.xdmf` (the
ParaView sidecar), :mod:`~sphsim.io.index` (the result index), :mod:`~sphsim.io.writer`
(:class:`ResultWriter`), :mod:`~sphsim.io.reader` (:func:`open_result`, :class:`Result`)
and :mod:`~sphsim.io.checkpoints`; this package is their one public surface.

Layout of an output directory ``DIR``::

    DIR/result.h5          the index: small, rewritten as frames are added
        attrs   case (str), dim (int), dx, h (float), config (JSON str), sphsim_version,
                format = "sphsim-result-1", n_frames (int), complete (bool)
        frames/000000 ...  one h5py ExternalLink per frame -> "frames/NNNNNN.h5:/"
        index/time (F,) float64, index/step (F,) int64, index/n_particles (F,) int64
    DIR/frames/NNNNNN.h5   one file per frame, written once
        attrs   time (float), step (int)
        position (N, d) float64   velocity (N, d) float64
        density, pressure, mass (N,) float64   kind (N,) int8 (0 = fluid)
    DIR/frames/NNNNNN.rRRRRR.h5   a run over MPI ranks: rank R's particles of frame N (the
                           six fields and ``id``, each row's place in the frame), written
                           by that rank; frames/NNNNNN.h5 then holds virtual datasets,
                           the pieces one after another in rank order, its ``id`` their
                           places, and attrs ``pieces`` (their names)
    DIR/result.xdmf        XDMF 3 temporal collection of Polyvertex grids that names the
                           frame files' datasets directly (``frames/NNNNNN.h5:/position``)
    DIR/checkpoint.h5      the latest restart point (:func:`write_checkpoint`)

Seen through h5py, ``h5py.File("DIR/result.h5")["frames/000003/position"]`` is frame 3's
positions. The links are relative; HDF5 looks for them next to ``result.h5`` before the
working directory, so the directory can be moved and read from anywhere. :class:`Result`
does not rely on that lookup: it opens the frame files itself. ParaView opens
``result.xdmf`` (Xdmf3 reader). In 2D, ``velocity`` has two components: ParaView loads
it, but it is not the active vector array, so glyphs need a Calculator first.

Crash safety: a kill (even SIGKILL, at any instant) leaves ``result.h5`` readable, listing
every frame whose :meth:`ResultWriter.write_frame` had returned — with ``list_every`` > 0
(what ``sphsim run`` uses: a rewrite at most once a second, and before every checkpoint),
every frame up to the last rewrite, which includes every frame before the last
checkpoint. Why:

1. Every file is written under a temporary name (``*.tmp``), closed, fsynced, then
   renamed over its final name with ``os.replace``, which is atomic on POSIX, and the
   directory is fsynced. So a final name always holds a complete old file or a
   complete new one, never part of one. The rename alone is enough if only the
   process dies, since the page cache survives it. The fsyncs make this hold after a
   power cut too (``durable=False`` skips them).
2. A frame file is in place before the index that lists it is written, and frame files
   are only deleted after an index that no longer lists them is in place. So every link
   in any ``result.h5`` points at a complete frame file.
3. ``result.xdmf`` is rebuilt after the index. At worst it misses the frames the newest
   index added, and :meth:`ResultWriter.resume` rebuilds it.

No HDF5 file is open between calls, so a kill never finds one half-updated. Rewriting the
index costs O(frames) links and numbers (about 10 µs a frame), never frame data.
Leftover ``*.tmp`` files and frame files the index does not list are harmless;
:meth:`ResultWriter.resume` removes them. One writer at a time: a writer takes an
advisory lock (``DIR/.sphsim.lock``, flock) that the kernel releases if it dies.

Checkpoints are written the same way (tmp, fsync, rename) with a CRC-32 per array, and
are read back bit for bit. Readers parse only numbers, strings and JSON: nothing is
evaluated or unpickled. Every problem with output is an :class:`OutputError`, with a
one-line message.
"""
from __future__ import annotations

from .checkpoints import read_checkpoint, write_checkpoint
from .files import (CHECKPOINT_FILE, CHECKPOINT_FORMAT, FRAMES_DIR, LOCK_FILE, RESULT_FILE,
                    RESULT_FORMAT, XDMF_FILE, OutputError)
from .reader import Result, open_result
from .writer import ResultWriter, write_frame_piece

__all__ = ["OutputError", "ResultWriter", "write_frame_piece", "Result", "open_result",
           "write_checkpoint", "read_checkpoint",
           "RESULT_FORMAT", "CHECKPOINT_FORMAT"]
