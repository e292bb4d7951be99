# Trace of the stiff ellipsoid bed settling (docs/results/ellipsoid_stiff_local_damping.txt): .venv/bin/python bench/trace_ellipsoid_settling.py case.toml
import sys, numpy as np, math
from refdem.simulation import Simulation
sim = Simulation.from_config(sys.argv[1], progress=False, overwrite=True)
st = sim.state
dt = sim.case.run.dt if hasattr(sim.case, "run") else 1.5e-6
chunk = int(0.02 / 1.5e-6)
g = 9.81
for k in range(60):
    sim.advance(chunk)
    st = sim.state
    n = st.nown
    f = np.linalg.norm(st.F[:n], axis=1) / (st.mass[:n] * g)
    i = int(np.argmax(f))
    rms, worst = sim.rest_measures()
    srt = np.sort(f)[::-1]
    print(f"t={(k+1)*chunk*1.5e-6:.3f} rms={rms:.2e} worst={worst:.4f} 2nd={srt[1]:.4f} i={i} |v|={np.linalg.norm(st.v[i]):.2e} |w|={np.linalg.norm(st.w[i]):.3f}", flush=True)
