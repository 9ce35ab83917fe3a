"""Run every benchmark: each ``benchmarks/bench_*.py`` module's ``main(argv)``, in name order.

Protocol for a benchmark module: a function ``main(argv: list[str] | None)`` that parses its
own options and accepts at least ``--quick`` (smaller sizes, for a smoke run). Arguments given
here after the flags of this script are passed on to every main.

Usage: ``python benchmarks/run.py [--quick] [--only NAME[,NAME...]] [--json PATH] [extra args for each main]``

A full run (no ``--quick``, no ``--only``) also writes ``benchmarks/results/latest.json``:
when and where it ran (UTC time, commit, CPU model, cores, memory, load average before and
after, Python, Numba, vector width), the command, and for each benchmark its seconds and
what its ``main`` returned (rows of measurements, where it returns them). ``make docs``
builds the performance page's tables from that file. ``--json PATH`` writes the same record
to PATH for any run.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
LATEST = HERE / "results" / "latest.json"
try:
    import sphsim  # noqa: F401
except ImportError:  # a source checkout that is not installed: use ../src
    sys.path.insert(0, str(HERE.parent / "src"))


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def _first_line(path: str, key: str) -> str | None:
    """The value of the first ``key: value`` line of a /proc file, or None."""
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _git(*args: str) -> str | None:
    try:
        p = subprocess.run(["git", *args], cwd=HERE.parent, capture_output=True, text=True,
                           timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return p.stdout.strip() if p.returncode == 0 else None


def machine() -> dict:
    """Where the benchmarks run: what a reader needs to compare two records."""
    import numba
    from sphsim.compilation import vector_setting
    mem = _first_line("/proc/meminfo", "MemTotal")
    commit = _git("rev-parse", "--short", "HEAD")
    if commit and _git("status", "--porcelain", "--untracked-files=no"):
        commit += " (with uncommitted changes)"
    return {"cpu": _first_line("/proc/cpuinfo", "model name") or platform.processor(),
            "cores": os.cpu_count(), "numba_threads": numba.config.NUMBA_NUM_THREADS,
            "memory_gib": round(int(mem.split()[0]) / 2**20, 1) if mem else None,
            "os": platform.platform(), "python": platform.python_version(),
            "numba": numba.__version__, "vectors": vector_setting(), "commit": commit}


def _jsonable(value):
    """``value`` if JSON can hold it as it is (rows of numbers and strings), else None."""
    try:
        json.dumps(value, allow_nan=False)
        return value
    except (TypeError, ValueError):
        return None


def write_record(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmp, path)
    print(f"wrote {path}", flush=True)


def peer_record(script: str, argv: list[str], started: str, load_before: list,
                rows: list[dict]) -> dict:
    """The record of a side-by-side benchmark (``vs_*.py``), in the form of ``make bench``'s:
    when, where, the command and its rows, kept at ``benchmarks/results/<script>.json``."""
    return {"format": "sphsim-bench-1", "started_utc": started,
            "command": f"python benchmarks/{script}.py" + "".join(f" {x}" for x in argv),
            "load_average_before": load_before, "machine": machine(),
            "benchmarks": {script: {"ok": True, "result": rows}},
            "finished_utc": _now(), "load_average_after": list(os.getloadavg())}


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="pass --quick to every benchmark")
    p.add_argument("--only", default=None,
                   help="run only bench_<ONLY>.py (a comma-separated list for several)")
    p.add_argument("--json", default=None, metavar="PATH",
                   help=f"write the record here (a full run writes {LATEST.relative_to(HERE.parent)})")
    a, rest = p.parse_known_args(argv)
    paths = sorted(HERE.glob("bench_*.py"))
    if a.only:
        names = [n.strip() for n in a.only.split(",") if n.strip()]
        unknown = [n for n in names if not any(q.stem in (f"bench_{n}", n) for q in paths)]
        if unknown:
            p.error(f"no benchmark named {', '.join(map(repr, unknown))}")
        paths = [q for q in paths if any(q.stem in (f"bench_{n}", n) for n in names)]
    out = Path(a.json) if a.json else (LATEST if not (a.quick or a.only) else None)
    record = {"format": "sphsim-bench-1", "started_utc": _now(),
              "command": "python benchmarks/run.py" + "".join(f" {x}" for x in
                                                           (argv if argv is not None
                                                            else sys.argv[1:])),
              "load_average_before": list(os.getloadavg()), "machine": machine(),
              "benchmarks": {}}
    failed = 0
    for path in paths:
        print(f"=== {path.name}", flush=True)
        t0 = time.perf_counter()
        entry = {"ok": True, "result": None}
        try:
            entry["result"] = _jsonable(load(path).main((["--quick"] if a.quick else [])
                                                        + rest))
        except Exception as exc:  # report and go on with the other benchmarks
            failed += 1
            entry = {"ok": False, "error": f"{type(exc).__name__}: {exc}", "result": None}
            print(f"{path.name} failed: {type(exc).__name__}: {exc}", flush=True)
        entry["seconds"] = round(time.perf_counter() - t0, 1)
        record["benchmarks"][path.stem] = entry
        print(f"=== {path.name}: {time.perf_counter() - t0:.1f} s\n", flush=True)
    record["finished_utc"] = _now()
    record["load_average_after"] = list(os.getloadavg())
    if out is not None:
        write_record(out, record)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
