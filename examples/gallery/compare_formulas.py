"""The seven formulas on one bed: the vertical stress and the asymmetry of each.

Reads the bundled 600-sphere LAMMPS bed (particles, contacts and wall contacts as CSV tables),
compares the seven formulas over the whole bed and draws sigma_zz and the two asymmetry
measures of each. Run from the repository:

    .venv/bin/python examples/gallery/compare_formulas.py [output directory]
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
table = sg.compare(snap)               # one row per formula: s_xx .. s_zz (Pa), rai, asymmetry
print(table[["s_xx", "s_yy", "s_zz", "rai", "asymmetry"]].to_string(float_format="%.4g"))

fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
names = list(table.index)
left.bar(names, -table["s_zz"], color="tab:blue")
left.set_ylabel("−σ_zz (Pa), compression positive")
left.set_title(f"{snap.n_particles} spheres, {snap.n_contacts} contacts")
x = range(len(names))
right.bar([k - 0.2 for k in x], 100 * table["rai"], width=0.4, label="RAI")
right.bar([k + 0.2 for k in x], 100 * table["asymmetry"], width=0.4, label="‖skew‖/‖σ‖")
right.set_xticks(list(x), names)
right.set_ylabel("%")
right.set_yscale("symlog", linthresh=1e-3)
right.legend()
right.set_title("asymmetry of each formula")
for ax in (left, right):
    ax.tick_params(axis="x", rotation=45)
fig.tight_layout()
fig.savefig(out / "compare_formulas.png", dpi=110)
print(f"wrote {out / 'compare_formulas.png'}")
