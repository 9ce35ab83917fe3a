"""The check and the strategy the random-configuration tests share (test_reliability,
test_sweep)."""
import contextlib
import io

from hypothesis import strategies as st

from sphsim import cases
from sphsim.cli import main


def case_configs(names, nx, values, max_size):
    """A hypothesis strategy of (case, overrides): a case from ``names``, ``nx`` from the
    strings ``nx``, and up to ``max_size`` of that case's parameters (or "nonsense") set to
    strings drawn from ``values``."""
    @st.composite
    def draw_one(draw):
        name = draw(st.sampled_from(names))
        params = [p.name for p in cases.get(name).params] + ["nonsense"]
        over = {"nx": draw(st.sampled_from(nx))}
        over.update(draw(st.dictionaries(st.sampled_from(params), values,
                                         max_size=max_size)))
        return name, over
    return draw_one()


def assert_run_ends_cleanly(tmp_path_factory, case, over, allowed=(0, 2, 3)):
    """``sphsim run CASE --steps 2 --set k=v ...`` ends with an exit code in ``allowed``;
    a refusal (2) is one ``sphsim: error:`` line and writes nothing."""
    d = tmp_path_factory.mktemp("h") / "o"
    args = ["run", case, "--steps", "2", "--quiet", "--out", str(d)]
    for k, v in over.items():
        args += ["--set", f"{k}={v}"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(args)
    lines = [l for l in err.getvalue().splitlines() if l.strip()]
    assert rc in allowed, (case, over, rc, err.getvalue())
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("sphsim: error:"), (case, over,
                                                                            err.getvalue())
        assert not d.exists()
