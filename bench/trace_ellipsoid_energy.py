"""The energy log of a settling run every 0.02 s from t = 0.8 s to 1.2 s (docs/results/ellipsoid_stiff_local_damping.txt):

    .venv/bin/python bench/trace_ellipsoid_energy.py bench/ellipsoid_stiff.toml
"""
import sys

from refdem.simulation import Simulation
sim = Simulation.from_config(sys.argv[1], progress=False, overwrite=True)
dt = sim.case.run.dt
chunk = int(round(0.02 / dt))
for k in range(60):
    sim.advance(chunk)
    if (k + 1) * 0.02 < 0.8:
        continue
    e = sim.energies()
    rms, worst = sim.rest_measures()
    print(f"t={(k+1)*chunk*dt:.2f} rms={rms:.2e} worst={worst:.4f} " + " ".join(f"{n}={v:.6e}" for n, v in e.items()), flush=True)
