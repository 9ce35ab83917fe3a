"""Case files: the schema (every documented key accepted; malformed files refused with one
line naming the key and its line), the example files at CI size, probes across a resume,
the force probe against the weight of water at rest, and the leak check."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphsim.casefile import SCHEMA, CaseFile
from sphsim.config import ConfigError
from sphsim.probes import read_probe
from sphsim.runner import resume_case, run_case

ROOT = Path(__file__).resolve().parents[1]

TANK = """\
[case]
name = "tank"
dim = 2

[fluid]
rho0 = 1000.0
gravity = [0.0, -9.81]
[[fluid.region]]
shape = {shape = "box", lo = [0.0, 0.0], hi = [0.4, 0.2]}

[resolution]
dx = 0.02

[[solid]]
name = "tank"
shape = {shape = "tank", lo = [0.0, 0.0], hi = [0.4, 0.4]}

[run]
t_end = 0.05

[output]
interval = 0.01
"""


def write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "sphsim.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


# -- every documented key ------------------------------------------------------------------

EVERY_KEY = """\
[case]
name = "every_key"
description = "a file that uses every key of the schema"
dim = 2

[domain]
periodic = {x = 0.8}

[fluid]
rho0 = 1000.0
nu = 1.0e-6
c0 = "auto"
velocity_scale = "auto"
gravity = [0.0, -9.81]
tait_xi = 7.0
tait_C = -1.0
hydrostatic = true
[[fluid.region]]
shape = {shape = "box", lo = [0.0, 0.0], hi = [0.8, 0.2], minus = [{shape = "circle", centre = [0.4, 0.1], radius = 0.05}]}
velocity = [0.0, 0.0]

[resolution]
dx = 0.02
h_over_dx = 1.5
kernel = "wendland_c2"

[scheme]
wall = "adami"
density_diffusion = "fourtakas"
delta = 0.1
shifting = 0.0
k = 1.0
viscous = "central"
viscosity_correction = "none"
lj_D = 0.0
reorder_every = 500
density_filter_every = 0

[[solid]]
name = "floor"
shape = {shape = "box", lo = [0.0, -0.06], hi = [0.8, 0.0]}
velocity = [0.0, 0.0]

[[solid]]
name = "cylinder"
shape = {shape = "circle", centre = [0.4, 0.1], radius = 0.05}
[solid.motion]
type = "rotation"
law = "sinusoid"
amplitude = 0.1
period = 1.0
phase = 0.0
centre = [0.4, 0.1]

[[probe]]
type = "point"
name = "p"
at = [0.2, 0.05]
fields = ["pressure", "velocity", "density"]
every = 0.01
[[probe]]
type = "gauge"
name = "g"
at = [0.2]
[[probe]]
type = "force"
name = "f"
solid = "cylinder"
[[probe]]
type = "energy"
name = "e"

[run]
t_end = 0.01
dt = "auto"
accept_unstable_dt = false
max_density_deviation = 0.1
device = "cpu"
precision = "float64"

[output]
interval = 0.005
"""


def test_schema_lists_every_key_the_documentation_gives():
    """docs/reference/case-files.md documents every key of the schema, and a file using all of them
    (motion and reference keys included) builds and runs."""
    doc = (ROOT / "docs" / "reference" / "case-files.md").read_text()
    for sec, keys in SCHEMA.items():
        assert f"[{sec}]" in doc or f"[[{sec}]]" in doc, sec
        for k in keys:
            if not k.startswith("_"):
                assert f"`{k}`" in doc, f"{sec}.{k} undocumented"


def test_a_file_with_every_key_runs(tmp_path):
    p = write(tmp_path, EVERY_KEY)
    sim = run_case(str(p), tmp_path / "out", steps=5, progress=False, threads=1)
    assert sim.state.step == 5
    for name in ("p", "g", "f", "e"):
        cols, data = read_probe(tmp_path / "out" / "probes" / f"{name}.csv")
        assert data.shape[0] >= 1 and np.all(np.isfinite(data[:, 2:]))


# -- malformed files --------------------------------------------------------------------------

def _replace(old, new, text=TANK):
    assert old in text
    return text.replace(old, new)


MALFORMED = {
    "not TOML": (_replace("dim = 2", "dim = = 2"), "not valid TOML"),
    "unknown section": (TANK + "\n[fluids]\nrho0 = 1.0\n", "fluids"),
    "unknown key": (_replace("rho0 = 1000.0", "rho0 = 1000.0\nrho = 1000.0"), "fluid.rho"),
    "missing section": (_replace("[resolution]\ndx = 0.02\n", ""), "resolution"),
    "missing key": (_replace("dx = 0.02", "h_over_dx = 1.5"), "resolution.dx"),
    "negative dx": (_replace("dx = 0.02", "dx = -0.02"), "resolution.dx"),
    "dx a string": (_replace("dx = 0.02", 'dx = "0.02"'), "resolution.dx"),
    "dim 4": (_replace("dim = 2", "dim = 4"), "case.dim"),
    "region without shape": (_replace('shape = {shape = "box", lo = [0.0, 0.0], hi = [0.4, 0.2]}', "velocity = [0.0, 0.0]"), "fluid.region[0].shape"),
    "unknown shape": (_replace('{shape = "box", lo = [0.0, 0.0], hi = [0.4, 0.2]}', '{shape = "boxx", lo = [0.0, 0.0], hi = [0.4, 0.2]}'), "fluid.region[0].shape.shape"),
    "empty box": (_replace("hi = [0.4, 0.2]}", "hi = [0.4, 0.0]}"), "fluid.region[0].shape.hi"),
    "overlapping regions": (_replace('[resolution]', '[[fluid.region]]\nshape = {shape = "box", lo = [0.1, 0.0], hi = [0.3, 0.1]}\n\n[resolution]'), "overlaps"),
    "region inside a solid": (_replace('hi = [0.4, 0.2]}', 'hi = [0.4, 0.2]}\n[[fluid.region]]\nshape = {shape = "box", lo = [0.41, 0.0], hi = [0.45, 0.1]}', ), "fluid.region[1].shape"),
    "3D shape in 2D": (_replace('{shape = "box", lo = [0.0, 0.0], hi = [0.4, 0.2]}', '{shape = "sphere", centre = [0.2, 0.1, 0.0], radius = 0.1}'), "3D shape"),
    "gravity components": (_replace("gravity = [0.0, -9.81]", "gravity = [0.0, -9.81, 0.0]"), "fluid.gravity"),
    "unknown wall model": (TANK + '\n[scheme]\nwall = "sticky"\n', "scheme.wall"),
    "unknown motion law": (_replace('[run]', '[solid.motion]\nlaw = "wobble"\n\n[run]'), "solid[0].motion.law"),
    "sinusoid without period": (_replace('[run]', '[solid.motion]\nlaw = "sinusoid"\namplitude = [0.01, 0.0]\n\n[run]'), "period"),
    "unknown probe": (TANK + '\n[[probe]]\ntype = "thermometer"\n', "probe[0].type"),
    "force on no solid": (TANK + '\n[[probe]]\ntype = "force"\nsolid = "lid"\n', "probe[0].solid"),
    "two solids one name": (TANK + '\n[[solid]]\nname = "tank"\nshape = {shape = "box", lo = [0.5, 0.5], hi = [0.6, 0.6]}\n', "solid[1].name"),
    "h_over_dx out of range": (_replace("dx = 0.02", "dx = 0.02\nh_over_dx = 9.0"), "resolution.h_over_dx"),
    "solid not a list": (_replace("[[solid]]", "[solid]"), "[[solid]]"),
    "unknown reference": (TANK + '\n[reference]\ntype = "oracle"\n', "reference"),
    "no velocity scale": (_replace("gravity = [0.0, -9.81]\n", ""), "fluid.velocity_scale"),
    "zero end time": (_replace("t_end = 0.05", "t_end = 0.0"), "run.t_end"),
    "density bound past 1": (_replace("t_end = 0.05", "t_end = 0.05\nmax_density_deviation = 1.5"), "run.max_density_deviation"),
    "negative filter period": (TANK + "\n[scheme]\ndensity_filter_every = -3\n", "scheme.density_filter_every"),
    "unknown periodic axis": (TANK + "\n[domain]\nperiodic = {w = 1.0}\n", "domain.periodic.w"),
    "point probe outside the dimension": (TANK + '\n[[probe]]\ntype = "point"\nat = [0.1, 0.1, 0.1]\n', "probe[0].at"),
}


@pytest.mark.parametrize("label", list(MALFORMED))
def test_malformed_file_is_refused_with_one_line(tmp_path, capsys, label):
    """``sphsim check`` (the CLI's main, in this process) exits 2 with one line."""
    from sphsim.cli import main
    text, needle = MALFORMED[label]
    p = write(tmp_path, text)
    code = main(["check", str(p)])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, (label, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0], (label, lines[0])
    # the line of the file is named where a key is
    if label not in ("not TOML", "missing section"):
        assert re.search(rf"{re.escape(str(p))}:\d+", lines[0]), lines[0]


def test_force_accepts_a_fixed_step_above_the_limit_in_a_case_file(tmp_path, capsys):
    """``--force`` means run.accept_unstable_dt for a case file: a fixed dt twice the
    acoustic limit is refused without it (exit 2, the limit named) and built with it."""
    from sphsim.cli import main
    p = write(tmp_path, TANK)
    assert main(["check", str(p)]) == 0
    limit = float(re.search(r"dt = ([0-9.e+-]+)", capsys.readouterr().out).group(1))
    dt = f"run.dt={2.0 * limit:.6g}"
    assert main(["check", str(p), "--set", dt]) == 2
    assert "stability limit" in capsys.readouterr().err
    assert main(["check", str(p), "--set", dt, "--force"]) == 0
    assert f"dt = {2.0 * limit:.4g}" in capsys.readouterr().out


def test_a_malformed_file_run_from_the_shell_is_one_line(tmp_path):
    p = write(tmp_path, MALFORMED["negative dx"][0])
    r = cli("run", p, "--out", tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()        # nothing written


def test_error_names_the_right_line(tmp_path):
    p = write(tmp_path, _replace("dx = 0.02", "dx = -0.02"))
    line = 1 + TANK.splitlines().index("dx = 0.02")
    with pytest.raises(ConfigError, match=rf":{line}: 'resolution.dx'"):
        CaseFile.load(p).build(CaseFile.load(p).configure())


def test_set_overrides_a_dotted_key(tmp_path):
    p = write(tmp_path, TANK)
    case = CaseFile.load(p)
    doc = case.configure({"resolution.dx": "0.01"})
    assert doc["resolution"]["dx"] == 0.01 and case.doc["resolution"]["dx"] == 0.02
    assert case.build(doc).state.n_fluid == 4 * case.build(case.configure()).state.n_fluid


# -- physics a case file gets right -------------------------------------------------------------

def test_force_on_the_tank_is_the_weight_of_the_water(tmp_path):
    """Water at rest in a tank: the force of the fluid on the tank is its weight, ρ0 g W H
    per unit depth (hydrostatic start, Adami walls: the wall pressure is extrapolated from
    the fluid with its hydrostatic part). Within 3 %: the kernel-scale layer at the free
    surface carries the truncated-support error of one row in ten."""
    p = write(tmp_path, TANK + '\n[[probe]]\ntype = "force"\nname = "f"\nsolid = "tank"\n'
                              'every = 0.005\n')
    run_case(str(p), tmp_path / "out", steps=3, progress=False, threads=1)
    cols, data = read_probe(tmp_path / "out" / "probes" / "f.csv")
    weight = 1000.0 * 9.81 * 0.4 * 0.2
    Fx, Fy = data[0, 2], data[0, 3]
    assert abs(Fy / -weight - 1) < 0.03, Fy / -weight
    assert abs(Fx) < 1e-6 * weight          # the side walls' pushes cancel by symmetry


def test_probes_continue_across_a_resume(tmp_path):
    """A run stopped and resumed writes the same probe files as an uninterrupted one: no
    gap, no duplicate, the same values."""
    text = TANK + ('\n[[probe]]\ntype = "gauge"\nname = "g"\nat = [0.1]\nevery = 0.002\n'
                   '[[probe]]\ntype = "energy"\nname = "e"\nevery = 0.003\n')
    p = write(tmp_path, text)
    run_case(str(p), tmp_path / "whole", steps=40, progress=False, threads=1)
    run_case(str(p), tmp_path / "split", steps=17, progress=False, threads=1)
    resume_case(tmp_path / "split", steps=40, progress=False, threads=1)
    for name in ("g", "e"):
        a = (tmp_path / "whole" / "probes" / f"{name}.csv").read_text()
        b = (tmp_path / "split" / "probes" / f"{name}.csv").read_text()
        assert a == b, name
        _, data = read_probe(tmp_path / "whole" / "probes" / f"{name}.csv")
        assert np.all(np.diff(data[:, 0]) > 0)


def test_leak_into_an_obstacle_stops_the_run(tmp_path):
    """A fluid particle inside a solid is a leak: the run stops with a message naming it."""
    text = _replace('[run]', '[[solid]]\nname = "block"\nshape = {shape = "box", lo = [0.3, '
                             '0.3], hi = [0.4, 0.4]}\n\n[run]')
    p = write(tmp_path, text)
    from sphsim.case import find
    case = find(str(p))
    setup = case.build(case.configure())
    setup.state.x[0] = [0.35, 0.35]     # put a fluid particle in the block
    from sphsim.monitors import HealthCheck, LeakCheck
    health = HealthCheck(rho0=1000.0)

    class S:
        state = setup.state
    msg = LeakCheck(setup.solids, health)(S)
    assert msg and "inside solid 'block'" in msg


# -- the examples ----------------------------------------------------------------------------

EXAMPLES_CI = {
    "wave_flume.toml": ["resolution.dx=0.05", "run.t_end=0.3"],
    "sloshing_tank.toml": ["resolution.dx=0.05", "run.t_end=0.3"],
    "dam_break_obstacle.toml": ["resolution.dx=0.05", "run.t_end=0.3"],
}


@pytest.mark.parametrize("name", list(EXAMPLES_CI))
def test_example_case_file_runs_at_ci_size(tmp_path, name):
    """Each example runs at a small size, writes its probes and plots, and its reference
    comparison reads them (the figures at full size: ``make validate``)."""
    args = [a for s in EXAMPLES_CI[name] for a in ("--set", s)]
    r = cli("run", ROOT / "examples" / name, *args, "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 0, r.stderr
    probes = list((tmp_path / "o" / "probes").glob("*.csv"))
    assert probes and all(p.with_suffix(".png").exists() for p in probes)
    from sphsim.case import find
    rows = find(str(ROOT / "examples" / name)).validate(tmp_path / "o")
    assert rows and all({"validation", "value", "target", "pass"} <= set(r) for r in rows)


HYDROSTATIC = """\
[case]
name = "tank_as_a_file"
dim = 2
[fluid]
rho0 = 1000.0
nu = 0.05
c0 = 31.32091952673165
velocity_scale = 3.132091952673165   # √(g H): the built-in case's velocity scale
gravity = [0.0, -9.81]
[[fluid.region]]
shape = {shape = "box", lo = [0.0, 0.0], hi = [1.0, 1.0]}
[resolution]
dx = 0.05
[scheme]
viscosity_correction = "lattice"
[[solid]]
name = "tank"
shape = {shape = "tank", lo = [0.0, 0.0], hi = [1.0, 1.2]}
[run]
t_end = 1.0
[output]
interval = 0.1
"""


def test_the_hydrostatic_tank_as_a_case_file_is_the_builtin_case(tmp_path):
    """The built-in hydrostatic tank (nx = 20) written as a case file builds the same
    particles in the same order — the wall lattice to one unit in the last place (the case
    file counts it from the origin, the built-in case from the outer wall face) — and 30
    steps of each agree to round-off."""
    from sphsim.case import find
    p = write(tmp_path, HYDROSTATIC)
    case, cfg = find("hydrostatic"), None
    A = case.build(case.configure())
    cb = find(str(p))
    B = cb.build(cb.configure())
    assert A.state.n_fluid == B.state.n_fluid and A.state.n == B.state.n
    assert np.array_equal(A.state.x[:A.state.n_fluid], B.state.x[:B.state.n_fluid])
    assert np.abs(A.state.x - B.state.x).max() <= 4e-16
    for f in ("u", "rho", "p", "m", "kind"):
        assert np.array_equal(getattr(A.state, f), getattr(B.state, f)), f
    assert A.dt == B.dt and A.model.describe() == B.model.describe()
    a = run_case("hydrostatic", tmp_path / "a", steps=30, progress=False, threads=1)
    b = run_case(str(p), tmp_path / "b", steps=30, progress=False, threads=1)
    nf = a.state.n_fluid
    assert np.abs(a.state.x[:nf] - b.state.x[:nf]).max() <= 1e-12
    # (fluid densities: a wall particle exactly one support from the fluid takes the
    # extrapolated state of a neighbour whose weight is 0 or an ulp above it)
    assert np.abs(a.state.rho[:nf] - b.state.rho[:nf]).max() <= 1e-9 * 1000.0


def test_the_health_bound_is_the_files_unless_the_command_line_gives_one(tmp_path):
    """``run.max_density_deviation`` sets the case's bound on |ρ/ρ0 − 1|, shown at start-up;
    ``--max-density-deviation`` overrides it; without either it is the default 0.10."""
    from sphsim.case import find as find_case
    from sphsim.monitors import MAX_DENSITY_DEVIATION
    from sphsim.runner import configure, derived_lines
    plain = find_case(str(write(tmp_path, TANK, "plain.toml")))
    assert plain.build(configure(plain)[1]).density_bound() == MAX_DENSITY_DEVIATION == 0.10
    text = _replace("t_end = 0.05", "t_end = 0.05\nmax_density_deviation = 0.3")
    case = find_case(str(write(tmp_path, text)))
    setup = case.build(configure(case)[1])
    assert setup.density_bound() == 0.3 and setup.density_bound(0.05) == 0.05
    assert any(line.startswith("health: density deviation allowed 0.3")
               for line in derived_lines(setup, {}))


def test_a_case_file_asking_for_cuda_is_refused_in_one_line_without_a_device(tmp_path):
    """``run.device = "cuda"`` is the case's own choice: with no device it stops before
    anything is written (exit 2, one line), and ``--device cpu`` on the command line runs it
    on the CPU. (CI has no GPU; with the CUDA simulator the device path is tests/test_gpu.py.)"""
    p = write(tmp_path, _replace("t_end = 0.05", 't_end = 0.05\ndevice = "cuda"'))
    r = cli("run", p, "--out", tmp_path / "gpu", "--steps", "2", "--quiet")
    if r.returncode == 0:   # (a machine with a CUDA device and numba-cuda: it ran there)
        assert (tmp_path / "gpu" / "result.h5").exists()
        return
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "cuda" in r.stderr.lower(), r.stderr
    assert not (tmp_path / "gpu" / "result.h5").exists()
    r = cli("run", p, "--out", tmp_path / "cpu", "--steps", "2", "--quiet", "--device", "cpu")
    assert r.returncode == 0, r.stderr
