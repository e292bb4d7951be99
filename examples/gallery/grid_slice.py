"""A stress field on a grid: sigma_zz and the solid fraction in a vertical slice of a bed.

Computes Bagi's stress in every cell of a 5 x 5 x 6 grid over the bundled LAMMPS bed and draws
the middle y layer of cells (an x-z slice). Run from the repository:

    .venv/bin/python examples/gallery/grid_slice.py [output directory]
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
field = sg.grid_stress(snap, "bagi", (5, 5, 6))      # field.sigma: (5, 5, 6, 3, 3) in Pa
grid = field.grid
j = grid.shape[1] // 2
extent = (grid.lo[0], grid.hi[0], grid.lo[2], grid.hi[2])
panels = [(-field.sigma[:, j, :, 2, 2], "−σ_zz (Pa)", "viridis"),
          (field.solid_fraction[:, j, :], "solid fraction", "cividis")]
fig, axes = plt.subplots(1, 2, figsize=(9, 4.5))
for ax, (values, label, cmap) in zip(axes, panels):
    im = ax.imshow(values.T, origin="lower", extent=extent, cmap=cmap, aspect="equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"{label}, cells iy = {j}")
    fig.colorbar(im, ax=ax, shrink=0.8)
fig.tight_layout()
fig.savefig(out / "grid_slice.png", dpi=110)
print(f"wrote {out / 'grid_slice.png'}; whole-grid mean sigma_zz {field.total()[2, 2]:.4g} Pa")
