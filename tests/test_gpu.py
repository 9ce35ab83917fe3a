"""The device path (sphsim.gpu) against the CPU path, under numba-cuda's simulator.

This machine and CI have no GPU: every kernel runs in numba-cuda's simulator
(NUMBA_ENABLE_CUDASIM=1), in one subprocess (tests/_gpu_worker.py) — the simulator replaces
numba.cuda when it is imported, which the rest of the suite must not see. The simulator
runs each thread as Python, so the cases are tiny and cover each feature once:

- cavity (nx 8): Adami walls, a moving lid, particle shifting with the transport stress;
  and with the seed's walls (wall=lj: twice the fluid's linear density, their continuity
  density, the Lennard-Jones repulsion), 10 steps;
- dam_break (nx 6): free surface, δ-SPH (Fourtakas), gravity, Tait ξ = 7;
- poiseuille (nx 6): a periodic axis with walls and a body force;
- taylor_green (nx 6): a periodic box without walls, float64 and float32 storage;
- hydrostatic3d (nx 4): 3D walls and gravity; taylor_green3d (nx 6): a 3D periodic box.

couette, hydrostatic, cavity3d and dam_break3d add no feature to these and are left out
(the simulator's time; each agrees to 1e-14 when run by hand through the same worker).
taylor_green3d runs 6 steps, taylor_green (float64 and float32) 20, the others 10. h = dx where the case allows it (fewer
neighbours; the same code). Skipped where numba-cuda is not installed.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba_cuda", reason="numba-cuda (in the test and gpu extras) is not "
                    "installed")

ROOT = Path(__file__).resolve().parents[1]
H1 = "h_over_dx=1.0"
CASES = {   # name: (case, nx, steps, overrides...)
    "cavity": ("cavity", 8, 10),
    "cavity_lj": ("cavity", 8, 10, "wall=lj"),
    "dam_break": ("dam_break", 6, 10, "backstop=pair"),   # (the device's backstop form)
    "poiseuille": ("poiseuille", 6, 10, H1),
    "taylor_green": ("taylor_green", 6, 20, H1),
    "hydrostatic3d": ("hydrostatic3d", 4, 10, H1),
    "taylor_green3d": ("taylor_green3d", 6, 6, H1),
}
# float64 on both sides, the same operations but for the order of each row's sums (the
# CPU's vectorised loop reassociates them) and fused multiply-adds: round-off, grown over
# the steps, far below this
TOL64 = 1e-12
# float32 storage rounds every gathered value to 2^-24 ≈ 6e-8 relative; the pressure sum
# over ~20 neighbours cancels to about a hundredth of its terms, and 20 steps accumulate:
# within 100 × 2^-24 of float64, and above float64 round-off (the float32 path is in use)
TOL32 = 100 * 2.0 ** -24


def _env(sim: bool) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    if sim:
        env["NUMBA_ENABLE_CUDASIM"] = "1"
    else:
        env.pop("NUMBA_ENABLE_CUDASIM", None)
        env["CUDA_VISIBLE_DEVICES"] = ""   # no device, even on a machine that has one
    return env


@pytest.fixture(scope="module")
def results():
    jobs = [[name, "compare", *map(str, spec)] for name, spec in CASES.items()]
    jobs += [["taylor_green_f32", "compare", "taylor_green", "6", "20", H1,
              "precision=float32"], ["momentum", "momentum"], ["health", "health"],
             ["cli", "cli"]]
    p = subprocess.run([sys.executable, str(ROOT / "tests" / "_gpu_worker.py"), "batch",
                        json.dumps(jobs)], env=_env(True), capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", list(CASES))
def test_device_agrees_with_cpu(results, name):
    r = results[name]
    assert r["steps"] == CASES[name][2]
    for field, err in r["agreement"].items():
        assert err <= TOL64, (name, field, err)


def test_float32_storage_agrees_to_its_precision(results):
    err = results["taylor_green_f32"]["agreement"]
    for field in ("x", "u", "rho"):
        assert TOL64 < err[field] <= TOL32, (field, err[field])


def test_momentum_conserved_in_a_periodic_box(results):
    r = results["momentum"]
    # the pair forces are antisymmetric: Σ m u changes only by the round-off of the sums
    for a, b in zip(r["p0"], r["p1"]):
        assert abs(b - a) <= 1e-13 * r["scale"], (a, b)


@pytest.mark.parametrize("what", ["nan", "density", "outside"])
def test_health_check_reports_as_the_cpu_check(results, what):
    device_msg, cpu_msg, restored = results["health"][what]
    assert device_msg is not None and device_msg == cpu_msg
    assert restored   # the device holds the last good state again


def test_cli_run_and_resume_on_the_device(results):
    r = results["cli"]
    assert r["rc"] == [0, 0, 0, 0]
    assert r["steps"] == [8, 8, 8]
    assert r["resume_identical"]     # stopped and resumed = uninterrupted, bit for bit
    assert r["vs_cpu"] <= TOL64


def test_no_device_is_a_one_line_error(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-m", "sphsim.cli", "run", "taylor_green", "--nx", "8",
                        "--steps", "2", "--out", str(out), "--device", "cuda"],
                       env=_env(False), capture_output=True, text=True, timeout=300)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sphsim: error: --device cuda"), p.stderr
    assert not out.exists()


def test_float32_needs_the_device(tmp_path):
    p = subprocess.run([sys.executable, "-m", "sphsim.cli", "run", "taylor_green", "--nx", "16",
                        "--steps", "2", "--out", str(tmp_path / "r"), "--precision",
                        "float32"], env=_env(False), capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2 and "--device cuda" in p.stderr
    assert not (tmp_path / "r").exists()
