"""A refdem run built and stepped from Python, its stress taken while it runs.

120 spheres of 1.5 mm placed at random in a 15 mm x 15 mm x 60 mm box fall and settle on its
floor. Every 0.02 s of simulated time the run's snapshot (exact accelerations included) gives a
depth profile of Bagi's sigma_zz on 1 x 1 x 8 cells over the bottom 24 mm; the last one is set
beside the weight of the particles above each depth over the floor's area (the walls carry a
little of it). Run from the repository (about 10 s):

    .venv/bin/python examples/gallery/refdem_from_python.py [output directory]
"""

import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import refdem  # noqa: E402
import stressgrid as sg  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/gallery")
out.mkdir(parents=True, exist_ok=True)
box = {"lo": [0.0, 0.0, 0.0], "hi": [0.015, 0.015, 0.06]}
case = {                                  # the tables of a case file, as a dict
    "material": {"youngs_modulus": 1e8, "poisson_ratio": 0.25, "density": 2650.0,
                 "friction": 0.5, "damping_ratio": 0.55},
    "particles": {"count": 120, "radius": 0.0015, "seed": 3, "placement": "random",
                  "region": box},
    "container": {**box, "walls": ["x-", "x+", "y-", "y+", "z-"]},
    "run": {"dt": 2e-6, "gravity": [0.0, 0.0, -9.81], "steps": 100000},
}         # sim.run() would run the 100,000 steps and write the case's outputs; here we step
sim = refdem.Simulation.from_config(case, progress=False)
chunk = 10000                             # 0.02 s
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.5))
history = []
for k in range(10):
    sim.advance(chunk)
    snap = sim.snapshot()                 # a stressgrid Snapshot of the current state
    field = sg.grid_stress(snap, "bagi", (1, 1, 8), bounds=(box["lo"], [0.015, 0.015, 0.024]))
    e = sim.energies()
    history.append((sim.time, e["kinetic"]))
    zc = field.grid.centers[0, 0, :, 2]
    if k in (1, 3, 5, 9):
        left.plot(-field.sigma[0, 0, :, 2, 2], zc, marker="o", label=f"t = {sim.time:.2f} s")
# the weight of the particles above each cell's centre over the box's floor area
x, m = snap.x, snap.mass
area = 0.015 * 0.015
weight = np.array([m[x[:, 2] > z].sum() * 9.81 / area for z in zc])
left.plot(weight, zc, "k--", label="weight above / area")
left.set_xlabel("−σ_zz (Pa)")
left.set_ylabel("z (m)")
left.legend(fontsize=8)
left.set_title("Bagi's σ_zz on 1 × 1 × 8 cells")
t, kin = np.array(history).T
right.semilogy(t, kin, marker=".")
right.set_xlabel("t (s)")
right.set_ylabel("kinetic energy (J)")
right.set_title(f"{sim.n} spheres settling")
fig.tight_layout()
fig.savefig(out / "refdem_from_python.png", dpi=110)
print(f"wrote {out / 'refdem_from_python.png'}")
