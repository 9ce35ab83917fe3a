"""The seed's wall model (``wall=lj``, §2): its wall state, and the lid-driven cavity with it.

The wall density is the exact integral of the continuity equation over the fluid,
ρ_w = ρ_w(0) + Σ_f m_f [w_wf(t) − w_wf(0)], bounded below by ρ0, its pressure the Tait law's,
and its viscous velocity Adami et al.'s ghost velocity 2 u_w − ũ_w: each checked against
the same sums written out with the kernel's NumPy methods. The cavity at CI size (nx = 20)
runs to t = 2 under the default health check.
"""
import numpy as np

from sphsim import kernels
from sphsim.eos import Tait
from sphsim.io import open_result
from sphsim.model import WCSPH
from sphsim.runner import resume_case, run_case
from sphsim.state import Kind, ParticleState
from sphsim.walls import wall_fluid_gather, wall_state_sweep
from sphsim.threads import equal_work_ranges
from sphsim.walls import box_walls, fluid_rows_of_walls, layers_for


def _tank(nx=8):
    """A fluid lattice in the unit square with lj walls on all four sides, at rest."""
    dx = 1.0 / nx
    h = 1.5 * dx
    g = (np.arange(nx) + 0.5) * dx
    xf = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    fluid = ParticleState.block(xf, m=dx * dx, rho=1.0)
    dxw = 0.5 * dx
    walls = box_walls([0, 0], [1, 1], dxw, layers_for(2 * h, dxw),
                      sides=[(True, True)] * 2, rho0=1.0)
    state = ParticleState.concat(fluid, walls)
    eos = Tait(rho0=1.0, c0=10.0, xi=1.0, C=-1.0)
    model = WCSPH(dim=2, h=h, dx=dx, eos=eos, nu=0.01, wall="lj")
    return state, model


def _fluid_mass_sums(state, model):
    """Σ_f m_f w_wf for every wall particle, by the kernel's NumPy method."""
    nf = state.n_fluid
    k = kernels.get(model.kernel.name, 2)
    r = np.linalg.norm(state.x[nf:, None, :] - state.x[None, :nf, :], axis=2)
    return (k.w(r, model.h) * state.m[None, :nf]).sum(axis=1)


def test_lj_wall_density_is_the_continuity_integral_bounded_by_rho0():
    state, model = _tank()
    nf = state.n_fluid
    model.update_neighbors(state, force=True)
    model.update_pressure(state)
    s0 = _fluid_mass_sums(state, model)
    # at the start every wall particle has its own density ρ0 (the integral's start)
    np.testing.assert_allclose(state.rho[nf:], 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(state.p[nf:], 0.0, rtol=0, atol=1e-12)
    # the fluid pressed towards the bottom wall (y < 0.5 scaled by 0.9) and drawn away
    # from the top one: a compressed and a rarefied wall
    state.x[:nf, 1] *= 0.9
    del state.extra["x_nlist"]     # (a list built at the moved positions)
    model.update_neighbors(state, force=True)
    model.update_pressure(state)
    expect = np.maximum(1.0 + _fluid_mass_sums(state, model) - s0, 1.0)
    np.testing.assert_allclose(state.rho[nf:], expect, rtol=0, atol=1e-12)
    bottom = state.x[nf:, 1] < 0.0
    top = state.x[nf:, 1] > 1.0
    assert state.rho[nf:][bottom].max() > 1.01      # compressed: it pushes back
    assert np.all(state.rho[nf:][top] == 1.0)       # the fluid left: no pull, ρ0
    np.testing.assert_allclose(state.p[nf:], 100.0 * (state.rho[nf:] - 1.0), rtol=1e-12,
                               atol=1e-12)


def test_lj_wall_viscous_velocity_is_the_ghost_velocity():
    state, model = _tank()
    nf = state.n_fluid
    rng = np.random.default_rng(3)
    state.u[:nf] = rng.normal(size=(nf, 2))
    lid = state.x[:, 1] > 1.0
    state.u[lid & (state.kind != Kind.FLUID), 0] = 1.0
    model.update_neighbors(state, force=True)
    model.update_pressure(state)
    k = kernels.get(model.kernel.name, 2)
    r = np.linalg.norm(state.x[nf:, None, :] - state.x[None, :nf, :], axis=2)
    w = k.w(r, model.h)
    sw = w.sum(axis=1)
    wet = sw > 0
    ghost = 2.0 * state.u[nf:][wet] - (w[wet] @ state.u[:nf]) / sw[wet, None]
    np.testing.assert_allclose(model._u_visc[nf:][wet], ghost, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(model._u_visc[nf:][~wet], state.u[nf:][~wet])


def test_wall_rows_are_the_fluid_entries_of_the_list_and_give_the_same_wall_state():
    state, model = _tank()
    nf = state.n_fluid
    state.x[:nf, 1] *= 0.9           # (some walls near the fluid, some far from it)
    state.u[:nf] = np.random.default_rng(3).normal(size=(nf, 2))
    state.p[:nf] = 1.0 + state.x[:nf, 1]
    model.update_neighbors(state, force=True)
    nl = model.neighbors
    rows = fluid_rows_of_walls(nl, nf)
    assert rows.offsets[nf] == 0     # fluid rows empty
    for w in range(nf, state.n):
        full = nl.indices[nl.offsets[w]:nl.offsets[w + 1]]
        np.testing.assert_array_equal(rows.indices[rows.offsets[w]:rows.offsets[w + 1]],
                                      full[full < nf])
    assert rows.n_pairs == int((nl.indices[nl.offsets[nf]:] < nf).sum()) > 0
    # the Adami wall state over either list: the same terms in the same order, bit for bit
    e = model.eos
    out = []
    for lst in (nl, rows):
        p, rho, uv = state.p.copy(), state.rho.copy(), np.zeros_like(state.u)
        tasks = equal_work_ranges(lst.offsets, nf, state.n, 5)   # (any ranges: the same bits)
        wall_state_sweep(state.x, state.u, rho, p, nf, lst.offsets, lst.indices, tasks,
                         model.box, model.kernel, model.h, np.array([0, -1.0]),
                         e.rho0, e.c0, e.xi, e.C, uv, p, rho)
        out.append((p, rho, uv))
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    # the compiled variant's sums are wall_fluid_gather's with the kernel table passed as
    # arrays and the axes as arguments, bit for bit
    k, hinv = model.kernel, 1.0 / model.h
    wet = 0
    for w in range(nf, state.n):
        sw, sa, su0, su1, _ = wall_fluid_gather(
            w, state.x, state.u, state.p, state.rho, np.array([0, -1.0]), nf, nl.offsets,
            nl.indices, model.box, k.breaks, k.coefs, hinv, False, False, False)
        if sw > 0.0:
            wet += 1
            assert out[0][0][w] == sa / sw
            assert out[0][2][w, 0] == 2.0 * state.u[w, 0] - su0 / sw
            assert out[0][2][w, 1] == 2.0 * state.u[w, 1] - su1 / sw
    assert wet > 0
    # into the arrays of the list it replaces: the same rows
    before = (rows.offsets.copy(), rows.indices.copy())
    again = fluid_rows_of_walls(nl, nf, reuse=rows)
    np.testing.assert_array_equal(again.offsets, before[0])
    np.testing.assert_array_equal(again.indices, before[1])


def test_lj_cavity_nx20_runs_to_t2_without_a_health_stop(tmp_path):
    out = tmp_path / "lj20"
    sim = run_case("cavity", out, overrides={"nx": 20, "wall": "lj", "output_interval": 0.1},
                   t_end=2.0, overwrite=True, progress=False)
    assert sim.stop_reason.startswith("end time"), sim.stop_reason
    res = open_result(out)
    assert res.times[-1] >= 2.0 - 1e-9
    dev = 0.0
    for i in range(res.n_frames):
        f = res.frame(i)
        rho = f["density"][f["kind"] == Kind.FLUID]
        dev = max(dev, float(np.abs(rho - 1.0).max()))
    # the weakly compressible limit of the health check (it ran every step, at 10 %)
    assert dev < 0.10, dev


def test_lj_cavity_resumed_equals_the_uninterrupted_run(tmp_path):
    # the continuity integral's start (state.extra['wall_rho_offset']) is checkpointed:
    # a resumed run continues the very same wall densities
    over = {"nx": 12, "wall": "lj"}
    whole = run_case("cavity", tmp_path / "whole", overrides=over, steps=60, overwrite=True,
                     progress=False, threads=1, checkpoint_seconds=None)
    run_case("cavity", tmp_path / "split", overrides=over, steps=30, overwrite=True,
             progress=False, threads=1, checkpoint_seconds=None)
    split = resume_case(tmp_path / "split", steps=60, progress=False, threads=1,
                        checkpoint_seconds=None)
    assert split.state.step == whole.state.step == 60
    for a in ("x", "u", "rho", "p"):
        np.testing.assert_array_equal(getattr(split.state, a), getattr(whole.state, a))
