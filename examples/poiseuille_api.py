"""Set up and run a case through the Python API (what `sphsim run` does), then compare the
velocity profile with the series solution.

    python examples/poiseuille_api.py
"""
import numpy as np

from sphsim.case import find
from sphsim.cases import poiseuille
from sphsim.io import ResultWriter
from sphsim.simulation import EveryTime, EveryWall, ProgressPrinter

case = find("poiseuille")                        # or a path: find("my_tank.toml")
cfg = case.configure({"nx": 16, "t_end": 0.5})   # defaults → your overrides
setup = case.build(cfg)                          # particles, model, δt, the whole scheme
sim = setup.simulation()                         # the integrator sphsim run uses
writer = ResultWriter("out/example_poiseuille", case="poiseuille", dim=2, dx=setup.model.dx,
                      h=setup.model.h, config=cfg, overwrite=True)
sim.add_writer(lambda s: writer.write_frame(s.state), EveryTime(0.1))
sim.add_callback(ProgressPrinter(), EveryWall(2.0))
print("stopped:", sim.run())
writer.close()

st = setup.state
nf = st.n_fluid
y, u = st.x[:nf, 1], st.u[:nf, 0]
err = np.abs(u - setup.reference(y, st.time)).max() / poiseuille.u_max(cfg)
print(f"t = {st.time:.3f} s: max |u - u_series| = {100 * err:.2f} % of u_max")
