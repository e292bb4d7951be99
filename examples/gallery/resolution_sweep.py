"""How the stress at one point depends on the cell size (the paper's grid-resolution sweep).

For grids of n x n x n cells over the bundled LAMMPS bed, the sigma_zz of the cell holding the
bed's centre, by Bagi's and Weber's formulas, against the cell's edge. Run from the repository:

    .venv/bin/python examples/gallery/resolution_sweep.py [output directory]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import stressgrid as sg  # noqa: E402

BED = Path(__file__).resolve().parents[2] / "data" / "lammps_bed"
out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/gallery")
out.mkdir(parents=True, exist_ok=True)

snap = sg.read(BED / "particles.csv", contacts=BED / "contacts.csv", walls=BED / "walls.csv")
shapes = [(n, n, n) for n in range(1, 8)]
fig, ax = plt.subplots(figsize=(6, 4))
for formula, marker in (("bagi", "o"), ("weber", "s")):
    table = sg.sweep(snap, formula, shapes)   # one row per shape: the centre cell's stress
    ax.plot(table["cell_dz"], -table["s_zz"], marker=marker, label=formula)
    print(table[["shape", "cell_dz", "count", "s_zz", "rai", "whole_region_check"]]
          .to_string(float_format="%.4g"))
ax.set_xlabel("cell height (m)")
ax.set_ylabel("−σ_zz of the centre cell (Pa)")
ax.set_title("grid-resolution sweep, n × n × n cells")
ax.legend()
fig.tight_layout()
fig.savefig(out / "resolution_sweep.png", dpi=110)
print(f"wrote {out / 'resolution_sweep.png'}")
