"""The case contract: cases found by name, by path, by entry point; the Python API runs the
same scheme as the CLI; derived defaults; validate's exit code; motion laws."""
from __future__ import annotations

import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphsim import cases
from sphsim.case import Case, find
from sphsim.config import ConfigError
from sphsim.motion import Constant, RampedSinusoid, Sinusoid, SolidMotion, Table, make_law
from sphsim.runner import configure, run_case
from sphsim.state import Kind, ParticleState

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "sphsim.cli", *map(str, args)],
                          capture_output=True, text=True, env=env)


def test_every_builtin_case_is_a_case_with_a_setup_that_holds_the_run():
    for name in cases.names():
        c = find(name)
        assert isinstance(c, Case) and c.name == name and c.description
        cfg = c.configure({"nx": 8} if name.endswith("3d") else {"nx": 10})
        s = c.build(cfg)
        assert s.output_interval > 0 and s.t_end > 0 and s.dt > 0
        assert s.state.n_fluid > 0


def test_python_api_runs_the_scheme_the_cli_runs(tmp_path):
    """``case.build(cfg).simulation()`` steps exactly as ``sphsim run`` (shifting, lid
    motion, reordering included): the same bits after 40 steps."""
    sim = run_case("cavity", tmp_path / "cli", overrides={"nx": 12}, steps=40,
                   progress=False, threads=1)
    case, cfg = configure("cavity", overrides={"nx": 12})
    api = case.build(cfg).simulation(steps=40, threads=1)
    assert api.integrator.shifting is not None and api.integrator.motions
    api.run()
    api.integrator.sync(api.state)          # as the CLI does before its last write
    for a, b in ((sim.state.x, api.state.x), (sim.state.u, api.state.u),
                 (sim.state.rho, api.state.rho)):
        assert np.array_equal(a, b)


def test_sound_speed_is_derived_from_the_users_parameters(tmp_path):
    """poiseuille with ν = 1, L = 1, F = 8: u_max = F L²/(8ν) = 1, so c0 = 10 (not the
    default flow's 2.5e-4 m/s), t_end = L²/ν; the run does not blow up."""
    case, cfg = configure("poiseuille", overrides={"nx": 10, "nu": 1, "L": 1, "F": 8})
    s = case.build(cfg)
    assert s.model.eos.c0 == pytest.approx(10.0)
    assert s.derived["auto"]["c0"][1].startswith("10 × u_max")
    assert s.t_end == pytest.approx(1.0)
    sim = run_case("poiseuille", tmp_path / "p", overrides={"nx": 10, "nu": 1, "L": 1,
                                                            "F": 8}, steps=200,
                   progress=False, threads=1)
    assert sim.stop_reason is not None and not sim.stop_reason.startswith("blow-up")
    assert np.all(np.abs(sim.state.x[:, 1]) < 2)


def test_validate_exits_3_when_the_run_blew_up(tmp_path):
    r = cli("validate", "cavity", "--nx", "10", "--set", "dt=0.05", "--force", "--steps",
            "200", "--out", tmp_path / "v", "--quiet")
    assert r.returncode == 3, (r.returncode, r.stderr[-300:])


def test_a_case_from_a_python_file(tmp_path):
    r = cli("run", ROOT / "examples" / "vortex_case.py", "--steps", "5", "--nx", "16",
            "--out", tmp_path / "v", "--quiet")
    assert r.returncode == 0, r.stderr
    r = cli("resume", tmp_path / "v", "--steps", "8", "--quiet")
    assert r.returncode == 0, r.stderr


def test_a_case_from_an_installed_packages_entry_point(tmp_path):
    """A throwaway package registers a case in the ``sphsim.cases`` entry-point group:
    ``sphsim cases`` lists it and ``sphsim run NAME`` runs it, sphsim unedited."""
    pkg = tmp_path / "site" / "mycases"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "vortex.py").write_text((ROOT / "examples" / "vortex_case.py").read_text()
                                   .replace('NAME = "vortex"', 'NAME = "my_vortex"'))
    dist = tmp_path / "site" / "mycases-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mycases\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[sphsim.cases]\nmy_vortex = mycases.vortex\n")
    import os
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path / "site")] + [p for p in os.environ.get("PYTHONPATH", "").split(
            os.pathsep) if p])}
    r = cli("cases", env=env)
    assert "my_vortex" in r.stdout, r.stdout + r.stderr
    r = cli("run", "my_vortex", "--nx", "16", "--steps", "3", "--out", tmp_path / "o",
            "--quiet", env=env)
    assert r.returncode == 0, r.stderr


def test_unknown_case_is_one_line():
    r = cli("run", "cavty", "--out", "/tmp/never")
    assert r.returncode == 2 and "did you mean 'cavity'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# -- motion laws ------------------------------------------------------------------------------

def test_sinusoid_and_its_rate():
    law = Sinusoid(amplitude=[0.1, 0.0], period=2.0, phase=0.3)
    for t in (0.0, 0.37, 1.9):
        s, v = law(t)
        assert s[0] == pytest.approx(0.1 * math.sin(math.pi * t + 0.3))
        eps = 1e-6
        ds = (law(t + eps)[0] - law(t - eps)[0]) / (2 * eps)
        assert v[0] == pytest.approx(ds[0], rel=1e-7)


def test_ramped_sinusoid_starts_smoothly_and_becomes_the_sinusoid():
    r = RampedSinusoid(amplitude=[1.0], period=1.0, ramp=2.0)
    s0, v0 = r(0.0)
    assert s0[0] == 0.0 and v0[0] == 0.0
    plain = Sinusoid(amplitude=[1.0], period=1.0)
    assert r(2.5)[0][0] == plain(2.5)[0][0]
    eps = 1e-6       # its rate is the derivative inside the ramp too
    assert r(0.7)[1][0] == pytest.approx((r(0.7 + eps)[0][0] - r(0.7 - eps)[0][0]) / (2 * eps),
                                         rel=1e-6)


def test_sinusoid_held_after_its_duration():
    law = Sinusoid(amplitude=[2.0], period=1.0, duration=1.25)
    s, v = law(3.0)
    assert s[0] == pytest.approx(2.0) and v[0] == 0.0


def test_table_is_piecewise_linear(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("t,x,y\n0,0,0\n1,2,0\n3,2,4\n")
    law = make_law("table", file=str(f))
    s, v = law(0.5)
    assert np.allclose(s, [1, 0]) and np.allclose(v, [2, 0])
    s, v = law(2.0)
    assert np.allclose(s, [2, 2]) and np.allclose(v, [0, 2])
    assert np.allclose(law(5.0)[0], [2, 4]) and np.allclose(law(5.0)[1], 0)
    with pytest.raises(ConfigError):
        make_law("table", times=[0, 0], values=[1, 2])


def test_rotation_keeps_radii_and_gives_omega_cross_r():
    th = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    x = np.stack([1 + 0.5 * np.cos(th), 2 + 0.5 * np.sin(th)], 1)
    st = ParticleState.block(x.copy(), m=1.0, rho=1.0, kind=Kind.WALL)
    mo = SolidMotion(np.arange(12), Constant(velocity=[0.7]), kind="rotation",
                     centre=[1.0, 2.0])
    mo.bind(st)
    mo.apply(st, 1.3)
    r = st.x - [1.0, 2.0]
    assert np.allclose(np.hypot(r[:, 0], r[:, 1]), 0.5)
    ang = np.arctan2(r[:, 1], r[:, 0])
    assert np.allclose(np.angle(np.exp(1j * (ang - th - 0.91))), 0, atol=1e-12)
    assert np.allclose(st.u, 0.7 * np.stack([-r[:, 1], r[:, 0]], 1))
    assert np.allclose(mo.to_body(st.x, 1.3), x)


def test_translation_moves_and_sets_velocity():
    x = np.array([[0.0, 0.0], [1.0, 0.0]])
    st = ParticleState.block(x.copy(), m=1.0, rho=1.0, kind=Kind.WALL)
    mo = SolidMotion([1], Sinusoid(amplitude=[0.1, 0.2], period=1.0))
    mo.bind(st)
    mo.apply(st, 0.25)
    assert np.allclose(st.x, [[0, 0], [1.1, 0.2]]) and np.allclose(st.u[1], 0, atol=1e-12)
    assert np.allclose(st.x[0], 0) and np.allclose(st.u[0], 0)


def test_a_validation_run_that_blew_up_is_a_miss(tmp_path):
    """Figures of a run cut short by a blow-up are not a result: every row is a miss and
    says why (a fixed δt 200× the acoustic limit, forced, as in test_reliability)."""
    from sphsim.validation import run_validation
    rows = run_validation(find("poiseuille"), tmp_path / "p",
                          {"nx": 10, "c0": 2.5e-3, "dt": 0.02, "accept_unstable_dt": True},
                          name="p", steps=400, threads=1)
    assert rows and all(r["stopped"].startswith("blow-up") for r in rows)
    assert not any(r["pass"] for r in rows)
    assert all("run stopped: blow-up" in r["value"] for r in rows)


def test_convergence_refuses_runs_that_did_not_reach_their_end(tmp_path):
    """The impact-pressure convergence compares finished runs only: a probe series from a
    run whose result is not marked complete makes the row a miss, whatever the figures."""
    from sphsim.references import Convergence
    names = ("coarse", "fine")
    for n in names:
        (tmp_path / n / "probes").mkdir(parents=True)
        (tmp_path / n / "probes" / "p.csv").write_text(
            "# sphsim probe p: point\nstep,time,pressure\n0,0,1000\n1,0.001,1000\n")
    ref = Convergence({"type": "convergence", "probe": "p", "column": "pressure",
                       "window": 0.0, "tolerance": 0.1,
                       "runs": {n: {"resolution.dx": 0.01} for n in names}}, 2)
    rows = ref.compare(find("poiseuille"), tmp_path / "fine")
    conv = [r for r in rows if "convergence" in r["validation"]]
    assert len(conv) == 1 and "change 0.0%" in conv[0]["value"]
    assert conv[0]["pass"] is False and "not at their end: coarse, fine" in conv[0]["value"]


def test_a_result_records_its_run_and_a_resume_adds_to_it(tmp_path):
    """result.h5 records how the run went (its stop reason, steps, seconds, speed, when and
    from which source); a resumed run adds its steps and seconds to the first segment's."""
    from sphsim.io import open_result
    from sphsim.runner import resume_case
    out = tmp_path / "c"
    sim = run_case("couette", out, overrides={"nx": 8}, steps=20, progress=False, threads=1)
    run = open_result(out).attrs["run"]
    assert run["steps"] == 20 == sim.steps_taken and run["stop_reason"] == sim.stop_reason
    assert run["particle_steps"] == 20 * sim.state.n
    assert 0 < run["stepping_s"] <= run["elapsed_s"] and run["finished"].endswith("Z")
    assert run["source"].startswith("0.")
    resume_case(out, steps=35, progress=False, threads=1)
    again = open_result(out).attrs["run"]
    assert again["steps"] == 35 and again["segments"] == 2
    assert again["particle_steps"] == 35 * sim.state.n
    assert again["elapsed_s"] > run["elapsed_s"]


def test_validation_reuses_a_stored_run_only_with_the_same_parameters(tmp_path):
    """--reuse scores a complete stored result made with the validation's parameters
    (its rows the stored run's figures, marked with its date) and runs again when a
    parameter differs or the stored run did not finish; the report puts rows against
    exact solutions first and marks the stored ones."""
    from sphsim.validation import run_validation, write_report
    case, over = find("couette"), {"nx": 8, "t_end": 0.05}
    first = run_validation(case, tmp_path / "c", over, name="c", threads=1)
    again = run_validation(case, tmp_path / "c", over, name="c", reuse=True)
    assert again[0]["stored"] and again[0]["value"] == first[0]["value"]
    assert again[0]["wall_s"] > 0 and again[0]["source"]
    changed = run_validation(case, tmp_path / "c", {**over, "t_end": 0.06}, name="c",
                             reuse=True, threads=1)
    assert not changed[0].get("stored")
    cut = run_validation(case, tmp_path / "d", over, name="d", steps=5, threads=1)
    assert not cut[0].get("stored")
    from sphsim.io import open_result
    assert open_result(tmp_path / "d").complete     # stopped at its --steps: complete,
    assert not run_validation(case, tmp_path / "d", over, name="d", reuse=True,   # but
                              threads=1)[0].get("stored")   # a run of other steps
    lit = {**again[0], "name": "lit", "reference": "published", "stored": None}
    text = write_report(tmp_path, [lit, again[0]], not_run=["cavity_re400"]).read_text()
    assert "## Not run for this report" in text and "`cavity_re400`" in text
    sw = find("standing_wave")     # an end time the case derives (five periods)
    assert sw.end_time(configure(sw)[1]) is None
    assert find("elliptical_drop").end_time(configure("elliptical_drop")[1]) == 0.0076
    assert text.index("## Against exact") < text.index("## Against published")
    assert text.index("| exact |") < text.index("| published |")
    assert " † |" in text and "## Scored from stored runs" in text


def test_a_partial_report_keeps_the_rows_of_earlier_runs(tmp_path):
    """A validation's run keeps its rows in its directory (rows.json: the rows, when, from
    which source); ``run_all`` over some of the validations writes a report with their
    fresh rows and the kept rows of the others, marked ‡ with the date they were scored,
    and lists as not run only those that have none."""
    import json
    from sphsim.validation import ROWS_FILE, run_all, stored_rows
    path, rows = run_all(tmp_path, names=["couette"], stream=io.StringIO())
    kept = stored_rows(tmp_path / "couette")
    assert kept["rows"][0]["value"] == rows[0]["value"] and kept["written"].endswith("UTC")
    assert kept["source"] and kept["machine"]
    # an earlier run of another validation, its rows kept
    (tmp_path / "poiseuille").mkdir()
    old = {**kept, "written": "2026-01-02 03:04 UTC",
           "rows": [{**kept["rows"][0], "name": "poiseuille", "value": "0.123"}]}
    (tmp_path / "poiseuille" / ROWS_FILE).write_text(json.dumps(old))
    text = run_all(tmp_path, names=["couette"], stream=io.StringIO())[0].read_text()
    assert "| 0.123 |" in text and " ‡ |" in text
    assert "## Kept from earlier runs" in text and "| poiseuille | 2026-01-02 03:04 UTC |" in text
    not_run = text.split("## Not run for this report")[1].split("##")[0]
    assert "`hydrostatic`" in not_run and "`poiseuille`" not in not_run
    assert "`couette`" not in not_run
