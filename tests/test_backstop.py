"""The wall-normal Lennard-Jones backstop (sphsim.backstop) against its definition: the same
force anywhere along a flat wall (where the pair form's varies), exactly φ(s) n there, zero
from s0 on; in the dam break it holds the fluid inside the tank."""
import numpy as np
import pytest

from sphsim import kernels, runner
from sphsim.backstop import normal_backstop
from sphsim.config import ConfigError
from sphsim.eos import Tait
from sphsim.model import WCSPH
from sphsim.neighbors import find_neighbors
from sphsim.pairs import wall_pair
from sphsim.runner import configure, run_case
from sphsim.state import Kind
from sphsim.threads import equal_work_ranges
from sphsim.walls import box_wall_geometry

DX, H, D = 1.0, 1.5, 2.0
S0 = 0.5 * DX


def _flat_wall(probe_x, probe_y, layers=3):
    """A floor of wall particles (spacing dx, rows at −dx/2, −3dx/2, …) under the line
    y = 0, and one fluid particle (row 0) at each (probe_x[i], probe_y)."""
    xs = np.arange(-8, 9) * DX
    wall = np.array([(x, -(j + 0.5) * DX) for j in range(layers) for x in xs])
    fluid = np.column_stack([probe_x, np.full(len(probe_x), probe_y)])
    return fluid, wall


def _forces(fluid, wall):
    """Each probe alone against the wall: (normal form, pair form) accelerations."""
    kern = kernels.get("wendland_c2", 2)
    out_n, out_p = [], []
    for p in fluid:
        x = np.vstack([p[None, :], wall])
        kind = np.r_[Kind.FLUID, np.full(len(wall), Kind.WALL)]
        normal, depth = box_wall_geometry(x, kind, [-np.inf, 0.0], [np.inf, np.inf])
        nl = find_neighbors(x, kern.radius(H), None)
        acc = np.zeros((1, 2))
        normal_backstop(x, nl.offsets, nl.indices, equal_work_ranges(nl.offsets, 0, 1), 1,
                        normal, depth, np.zeros(2), kern.breaks, kern.coefs, H, S0, D, acc)
        out_n.append(acc[0])
        sep = p[None, :] - wall
        c = np.array([wall_pair(float(r2), DX, D) for r2 in (sep ** 2).sum(axis=1)])
        out_p.append((c[:, None] * sep).sum(axis=0))
    return np.array(out_n), np.array(out_p)


def test_the_force_is_phi_of_the_distance_along_the_normal_anywhere_along_a_flat_wall():
    s = 0.3 * DX                                   # closer than the first row starts
    along = np.linspace(0.0, DX, 7)                # over one wall spacing
    fn, fp = _forces(*_flat_wall(along, s))
    q4 = (S0 / s) ** 4
    phi = D * (q4 ** 3 - q4) / s
    np.testing.assert_allclose(fn[:, 1], phi, rtol=1e-12)
    assert np.all(fn[:, 0] == 0.0)                 # no force along the wall
    # the pair form at the same height: its push varies along the wall and drags along it
    assert fp[:, 1].max() > 1.5 * fp[:, 1].min()
    assert np.abs(fp[:, 0]).max() > 0.1 * fp[:, 1].max()


def test_no_force_from_where_the_fluid_starts_and_a_bounded_one_at_the_wall_line():
    fn, _ = _forces(*_flat_wall(np.array([0.0, 0.37]), S0))
    assert np.all(fn == 0.0)
    fn, _ = _forces(*_flat_wall(np.array([0.0]), -0.2 * DX))   # past the wall line
    q4 = (1 / 0.05) ** 4
    np.testing.assert_allclose(fn[0, 1], D * (q4 ** 3 - q4) / (0.05 * S0), rtol=1e-12)


def test_refusals():
    eos = Tait(rho0=1.0, c0=10.0)
    with pytest.raises(ConfigError, match="unknown backstop"):
        WCSPH(dim=2, h=H, dx=DX, eos=eos, backstop="mirror")
    mod, cfg = configure("dam_break", overrides={"nx": 8})
    assert "backstop 'normal'" in runner._cpu_only(mod.build(cfg))
    mod, cfg = configure("dam_break", overrides={"nx": 8, "backstop": "pair"})
    assert runner._cpu_only(mod.build(cfg)) is None


def test_the_device_path_refuses_it():
    pytest.importorskip("numba_cuda", reason="numba-cuda (test and gpu extras) not installed")
    from sphsim.gpu.stepper import check_supported
    mod, cfg = configure("dam_break", overrides={"nx": 8})
    with pytest.raises(ConfigError, match="runs on the CPU only"):
        check_supported(mod.build(cfg).model, None, 0)


@pytest.mark.parametrize("case,over", [("dam_break", {"nx": 12}),
                                       ("dam_break3d", {"nx": 6, "depth": 1.0,
                                                        "backstop": "normal"})])
def test_the_dam_break_keeps_its_fluid_inside_the_tank(tmp_path, case, over):
    sim = run_case(case, tmp_path / case, overrides={**over, "t_end": 0.06}, progress=False,
                   threads=1)
    st = sim.state
    assert sim.stop_reason.startswith("end time"), sim.stop_reason
    assert sim.model.backstop == "normal" and sim.model.lj_D > 0
    x = st.x[: st.n_fluid]
    W = 6.0 * 0.05715 if case == "dam_break" else 5.0 * 0.05715
    assert x[:, 0].min() > 0.0 and x[:, 1].min() > 0.0 and x[:, 0].max() < W
    if case == "dam_break3d":
        assert x[:, 2].min() > 0.0 and x[:, 2].max() < 0.05715 * 1.0
