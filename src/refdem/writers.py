"""A run's files: the output directory's check, the energy and grid tables, the run summary,
a LAMMPS data file of the state, and the block boundaries as VTK. Every file is written under
a temporary name and published when complete (stressgrid's ``atomic_output``)."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from stressgrid import InputError
from stressgrid.output import atomic_output, check_targets

__all__ = ["OUTPUT_NAMES", "Every", "check_outputs", "write_csv", "write_summary",
           "write_data_file", "write_blocks"]

#: the files a run writes in its output directory (besides ``blocks/blocks_<step>.vtu``)
OUTPUT_NAMES = ("frames.h5", "final.h5", "energy.csv", "walls.csv", "cell.csv", "grid_stress.csv",
                "grid_stress.vti", "cg.csv", "cg.vti", "run.txt", "checkpoint.h5")
_BLOCK_FILE = re.compile(r"blocks_\d+\.vtu")


class Every:
    """When a periodic operation is due: at the steps that are multiples of ``period`` (never
    for a period of 0)."""

    def __init__(self, period):
        self.period = int(period)

    def due(self, step) -> bool:
        return self.period > 0 and step % self.period == 0

    def steps_to_next(self, step) -> int:
        return self.period - step % self.period


def check_outputs(out_dir, overwrite=False) -> list:
    """Refuse, before a run, an output directory that is a file, holds files refdem did not
    write (anything but :data:`OUTPUT_NAMES` and ``blocks/``) or, without ``overwrite``, any
    earlier output; create it. Returns the output paths. Raises stressgrid's ``InputError`` /
    ``OutputExistsError``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: is a file, expected an output directory")
    blocks = out / "blocks"
    if blocks.exists() and not blocks.is_dir():
        raise InputError(f"{blocks}: is a file, expected the directory of block outputs")
    found = sorted(out.iterdir()) if out.is_dir() else []
    block_files = sorted(blocks.iterdir()) if blocks.is_dir() else []
    foreign = [q for q in found if q.name not in OUTPUT_NAMES + ("blocks",)] + \
        [q for q in block_files if not _BLOCK_FILE.fullmatch(q.name)]
    if foreign and not overwrite:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        raise InputError(f"{out}: holds {foreign[0].relative_to(out)}{more}, which refdem did "
                         f"not write; expected a new or empty directory, or one of refdem's "
                         f"outputs (use --force to write there anyway)")
    return check_targets([out / name for name in OUTPUT_NAMES] +
                         [q for q in block_files if _BLOCK_FILE.fullmatch(q.name)], overwrite)


def write_csv(path, rows, overwrite=False):
    """Rows (dicts with the same keys) as a CSV table; nothing when there are none."""
    if not rows:
        return
    keys = list(rows[0])
    with atomic_output(path, overwrite) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for row in rows:
            w.writerow(row)


def write_summary(path, overwrite=False, **fields):
    """``run.txt``: one ``name value`` line per field."""
    with atomic_output(path, overwrite) as tmp:
        tmp.write_text("".join(f"{k} {v}\n" for k, v in fields.items()))


def write_data_file(path, st, box_lo, box_hi, density, step, time, overwrite=False):
    """The owned particles of ``st`` as a LAMMPS/LIGGGHTS data file (``atom_style granular`` /
    ``sphere``: ``id type diameter density x y z``, then ``Velocities``)."""
    p = Path(path)
    lo, hi = box_lo, box_hi
    n = st.nown
    lines = [f"refdem state at step {step} (t = {time:.9g} s)", "",
             f"{n} atoms", "1 atom types", "",
             f"{lo[0]:.17g} {hi[0]:.17g} xlo xhi", f"{lo[1]:.17g} {hi[1]:.17g} ylo yhi",
             f"{lo[2]:.17g} {hi[2]:.17g} zlo zhi", "", "Atoms", ""]
    for k in range(n):
        x = st.x[k]
        lines.append(f"{st.gid[k]} 1 {2 * st.radius[k]:.17g} {density:.17g} "
                     f"{x[0]:.17g} {x[1]:.17g} {x[2]:.17g}")
    lines += ["", "Velocities", ""]
    for k in range(n):
        v, w = st.v[k], st.w[k]
        lines.append(f"{st.gid[k]} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} "
                     f"{w[0]:.17g} {w[1]:.17g} {w[2]:.17g}")
    with atomic_output(p, overwrite) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return p


def write_blocks(path, dom, counts, lo, hi, margin, overwrite=False):
    """The block boundaries (VTK unstructured grid, one hexahedron per block with its rank and
    particle count ``counts``; outer faces drawn ``margin`` beyond the particles' extent
    ``lo``..``hi``); rank 0."""
    import pyvista as pv

    cells, points = [], []
    for r in range(dom.size):
        blo, bhi = dom.block_bounds(r)
        blo = np.where(np.isfinite(blo), blo, lo - margin)
        bhi = np.where(np.isfinite(bhi), bhi, hi + margin)
        base = len(points)
        for z in (0, 1):
            for y, x in ((0, 0), (1, 0), (1, 1), (0, 1)):
                points.append([(blo, bhi)[x][0], (blo, bhi)[y][1], (blo, bhi)[z][2]])
        cells.append([8] + list(range(base, base + 8)))
    # VTK hexahedron order: bottom face then top face, counter-clockwise
    pts = np.array(points)
    order = [0, 3, 2, 1, 4, 7, 6, 5]
    for c in cells:
        c[1:] = [c[1 + k] for k in order]
    grid = pv.UnstructuredGrid(np.array(cells).ravel(),
                               np.full(len(cells), pv.CellType.HEXAHEDRON), pts)
    grid.cell_data["rank"] = np.arange(dom.size)
    grid.cell_data["particles"] = counts
    with atomic_output(path, overwrite) as tmp:
        grid.save(str(tmp))
    return Path(path)
