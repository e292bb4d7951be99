"""Write the LAMMPS peer fixture: a real LAMMPS run on 2 MPI processes of a periodic bed.

Run from the repository root (needs Debian's ``lammps`` package, ``/usr/bin/lmp`` and its
``/usr/bin/mpirun``):

    .venv/bin/python tests/data/lammps_peer/make_run.py

It writes the deck ``in.periodic`` and its included files, runs
``mpirun -np 2 lmp -in in.periodic``, and keeps what LAMMPS wrote: gzipped per-step,
per-processor dumps (``atoms.<step>.<proc>.dump.gz`` ...), the summed pair virial of every dumped
step (``virial.txt``) and the log. The README says what each file is.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SEED = 4817
R = 1.5e-3
A = 3.5e-3           # lattice spacing of the start
JIGGLE = 2e-4        # random displacement of each lattice site (at most), so gaps stay open
L = 3 * A            # periodic edge in x and z: 3.5 diameters, more than 2 contact distances
H = 0.05             # y extent (fixed boundary; floor wall at y = 0)
DT = 2e-6
EVERY = 50000
STEPS = 150000
MODEL = "hertz/material 1e7 0.3 0.25 tangential mindlin NULL 1.0 0.5 damping tsuji"

SETTINGS = f"""# included by in.periodic: the contact law and the floor
variable    model string "{MODEL}"
pair_style  granular
pair_coeff  * * ${{model}}
fix         floor all wall/gran granular ${{model}} yplane 0.0 NULL contacts
"""

GRAVITY = """# included by in.periodic: gravity along -y
variable    g equal 9.81
fix         grav all gravity ${g} vector 0 -1 0
"""

DECK = f"""# LAMMPS peer fixture for stressgrid (tests/data/lammps_peer/README.md)
units       si
atom_style  sphere
atom_modify map array
boundary    p f p
newton      off
comm_modify vel yes
region      box block 0 {L} 0 {H} 0 {L}
create_box  1 box
lattice     sc {A}
region      rain block 0 {L} {2 * R} {H - R} 0 {L} units box
create_atoms 1 region rain
displace_atoms all random {JIGGLE} {JIGGLE} {JIGGLE} {SEED} units box
set         type 1 diameter {2 * R}
set         type 1 density 2650
velocity    all set 0.0 -0.2 0.0
neighbor    3e-4 bin
neigh_modify delay 0 every 1 check yes
include     in.settings
include     in.gravity
fix         integ all nve/sphere
timestep    {DT}

compute     pl all pair/local dist fx fy fz p1 p2 p3 p4 p5 p6 p7 p8 p9 p10 p11 p12
compute     pp all property/local patom1 patom2
compute     sa all stress/atom NULL pair
compute     vsum all reduce sum c_sa[1] c_sa[2] c_sa[3] c_sa[4] c_sa[5] c_sa[6]
variable    nwall atom f_floor[1]
variable    v1 equal c_vsum[1]
variable    v2 equal c_vsum[2]
variable    v3 equal c_vsum[3]
variable    v4 equal c_vsum[4]
variable    v5 equal c_vsum[5]
variable    v6 equal c_vsum[6]
fix         pv all print {EVERY} "$(step) ${{v1}} ${{v2}} ${{v3}} ${{v4}} ${{v5}} ${{v6}}" file virial.txt screen no title "# step, pair virial summed over atoms (compute stress/atom NULL pair; xx yy zz xy xz yz, Pa m^3)"

dump        da all custom/gz {EVERY} atoms.*.%.dump.gz id type x y z ix iy iz vx vy vz omegax omegay omegaz fx fy fz radius mass
dump_modify da format float %.17g
dump        dp all local/gz {EVERY} pairs.*.%.dump.gz index c_pp[1] c_pp[2] c_pl[*]
dump_modify dp format float %.17g
dump        dw all custom/gz {EVERY} walls.*.%.dump.gz id radius x y z f_floor[*]
dump_modify dw format float %.17g thresh v_nwall > 0.5
thermo      {EVERY}
run         {STEPS}
"""


def main():
    for f in HERE.glob("*.dump.gz"):
        f.unlink()
    (HERE / "in.settings").write_text(SETTINGS)
    (HERE / "in.gravity").write_text(GRAVITY)
    (HERE / "in.periodic").write_text(DECK)
    if "--no-run" in sys.argv:
        return
    mpirun = shutil.which("mpirun") or "/usr/bin/mpirun"
    subprocess.run([mpirun, "--allow-run-as-root", "--oversubscribe", "-np", "2", "/usr/bin/lmp",
                    "-in", "in.periodic", "-log", "log.lammps", "-screen", "none", "-nocite"],
                   cwd=HERE, check=True)


if __name__ == "__main__":
    main()
