"""The command line: listing, per-case help, a tiny run into HDF5, and bad input → exit 2."""
import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from sphsim.cli import main
from sphsim.io import open_result


def test_cases_lists_every_case(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    for name in ("poiseuille", "couette", "hydrostatic", "taylor_green"):
        assert name in out


def test_case_help_lists_parameters(capsys):
    assert main(["run", "poiseuille", "--help"]) == 0
    out = capsys.readouterr().out
    assert "nu" in out and "F" in out and "h_over_dx" in out


def test_run_writes_result_layout(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "couette", "--nx", "8", "--t-end", "0.01", "--out", str(out),
                 "--set", "output_interval=0.005"]) == 0
    err = capsys.readouterr().err
    assert "dt =" in err and "particles:" in err and "LJ D" in err
    with h5py.File(out / "result.h5", "r") as f:
        assert f.attrs["case"] == "couette" and int(f.attrs["dim"]) == 2
        cfg = json.loads(f.attrs["config"])
        assert cfg["nx"] == 8
        names = sorted(f["frames"])
        assert len(names) >= 2 and names[0] == "000000"
        fr = f["frames"][names[-1]]
        n = fr["position"].shape[0]
        for ds, shape in (("velocity", (n, 2)), ("density", (n,)), ("pressure", (n,)),
                          ("mass", (n,)), ("kind", (n,))):
            assert fr[ds].shape == shape
        assert fr.attrs["time"] >= 0.01 - 1e-12
        assert set(np.unique(fr["kind"][...])) == {0, 1}
    assert (out / "result.xdmf").exists()


@pytest.mark.parametrize("args, needle", [
    (["run", "couete"], "unknown case 'couete'; did you mean 'couette'"),
    (["run", "couette", "--set", "nuu=1"], "did you mean 'nu'"),
    (["run", "couette", "--set", "nu=abc"], "expects a number"),
    (["run", "couette", "--set", "nu=-1"], "must be > 0"),
    (["run", "couette", "--set", "c0=0"], "'c0' must be > 0"),
    (["run", "couette", "--set", "h_over_dx=9"], "h_over_dx"),
    (["run", "couette", "--set", "dt=1"], "exceeds"),
    (["run", "couette", "--config", "/nonexistent.toml"], "does not exist"),
    # a hand-set Lennard-Jones strength so stiff that its time step needs 1e11 steps
    (["run", "couette", "--set", "wall=lj", "--set", "lj_D=2.6e11"], "wall repulsion limit"),
    # periodic lengths shorter than two search radii (found by the random-config test)
    (["run", "couette", "--set", "nx=4", "--set", "columns=1"], "shorter than twice"),
    (["run", "taylor_green", "--nx", "4"], "shorter than twice the search radius"),
    # found by a random-configuration sweep over every case (2026-12-15): a range beyond
    # the support, and the mirror wall model in a case without wall normals
    (["run", "couette", "--set", "wall=lj", "--set", "lj_r0=2"], "exceeds the kernel support"),
    (["run", "dam_break", "--set", "wall=adami_mirror", "--set", "backstop=pair"],
     "does not provide"),
    (["validate", "all", "--only", "nope"], "no validation named 'nope'"),
    (["run", "couette", "--t-end", "nan"], "--t-end must be a positive, finite time"),
])
def test_bad_input_exit_2_one_line(tmp_path, args, needle):
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "sphsim.cli", *args, "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert not out.exists()  # nothing written


def test_existing_result_is_refused_and_kept(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "couette", "--nx", "8", "--t-end", "0.005", "--out", str(out),
                 "--quiet"]) == 0
    before = (out / "result.h5").read_bytes()
    assert main(["run", "couette", "--nx", "8", "--t-end", "0.005", "--out", str(out),
                 "--quiet"]) == 2
    assert (out / "result.h5").read_bytes() == before


def test_stiff_wall_repulsion_sets_the_time_step(tmp_path):
    """A stiff hand-set LJ strength D is resolved by the wall limit 0.5 r0 / √(8 D) (it
    would blow up at the acoustic step): two steps run cleanly."""
    out = tmp_path / "o"
    assert main(["run", "couette", "--set", "wall=lj", "--set", "lj_D=2.6e11", "--steps", "2",
                 "--quiet", "--out", str(out)]) == 0


ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_example_script_runs_and_matches_the_series(tmp_path):
    """examples/poiseuille_api.py, as a user runs it (its output lands under the cwd)."""
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "poiseuille_api.py")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "end time 0.5 reached" in p.stdout
    err = float(p.stdout.split("max |u - u_series| =")[1].split("%")[0])
    assert err < 2.0, p.stdout   # the validation's tolerance (2 % of u_max)
    assert (tmp_path / "out" / "example_poiseuille" / "result.h5").exists()


def test_docs_operator_snippet_runs():
    """The operator-library example of docs/howto/operators.md, verbatim (its own assert
    included): the page says the test suite runs it as written."""
    text = (ROOT / "docs" / "howto" / "operators.md").read_text()
    blocks = text.split("```python\n")[1:]
    code = next(b.split("\n```", 1)[0] for b in blocks if "op.inner" in b)
    assert "assert" in code
    exec(compile(code, "docs/howto/operators.md", "exec"), {})


def test_resume_t_end_replaces_a_stored_step_limit(tmp_path, capsys):
    """`resume --steps 0` stores a step limit; a later `resume --t-end T` must run to T
    (it was silently a no-op), and a resume that has nothing to do says so."""
    out = tmp_path / "r"
    assert main(["run", "couette", "--nx", "8", "--t-end", "0.02", "--out", str(out),
                 "--quiet"]) == 0
    assert main(["resume", str(out), "--steps", "0", "--quiet"]) == 0
    assert "nothing to step" in capsys.readouterr().err
    assert main(["resume", str(out), "--t-end", "0.04", "--quiet"]) == 0
    r = open_result(out)
    assert r.times[-1] >= 0.04 - 1e-12 and r.steps[-1] == 16
    assert main(["run", "couette", "--nx", "8", "--t-end", "-1", "--out",
                 str(tmp_path / "neg")]) == 2
    assert not (tmp_path / "neg").exists()
