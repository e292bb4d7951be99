"""Trace a settling run every 0.02 s of simulated time, to 1.2 s: rms speed, the largest and
second-largest unbalanced force over weight, and that particle's row, |v| and |w|
(docs/results/ellipsoid_stiff_local_damping.txt).

    .venv/bin/python bench/trace_ellipsoid_settling.py bench/ellipsoid_stiff.toml
"""

import sys

import numpy as np

from refdem.simulation import Simulation

sim = Simulation.from_config(sys.argv[1], progress=False, overwrite=True)
dt = sim.case.run.dt
chunk = int(round(0.02 / dt))
g = float(np.linalg.norm(sim.gravity))
for k in range(60):
    sim.advance(chunk)
    st = sim.state
    n = st.nown
    f = np.linalg.norm(st.F[:n], axis=1) / (st.mass[:n] * g)
    i = int(np.argmax(f))
    rms, worst = sim.rest_measures()
    srt = np.sort(f)[::-1]
    print(f"t={(k + 1) * chunk * dt:.3f} rms={rms:.2e} worst={worst:.4f} 2nd={srt[1]:.4f} i={i} "
          f"|v|={np.linalg.norm(st.v[i]):.2e} |w|={np.linalg.norm(st.w[i]):.3f}", flush=True)
