"""Write the LIGGGHTS primitive-wall fixture: a real LIGGGHTS 3.8.0 run of a bed in a box of
primitive walls (``fix wall/gran ... primitive ... store_force yes``), gravity along -y.

Run from the repository root (needs Debian's ``liggghts`` package, ``/usr/bin/liggghts``):

    .venv/bin/python tests/data/liggghts_primitive/make_run.py

It writes the deck ``in.box`` and its included ``in.gravity``, runs ``liggghts -in in.box`` on
one core, and keeps the one-file-per-step dumps (``atoms.<step>.dump``, ``pairs.<step>.dump``),
the summed pair stress of every dumped step (``stress.txt``) and the log.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
LX, LY, LZ = 0.012, 0.04, 0.012
R = 1.5e-3
N = 120
NPAIR = 25           # the default keyword set: 22 columns and 3 of tangential history
EVERY = 25000
STEPS = 100000
WALLS = {"floor": "yplane 0.0", "xlo": "xplane 0.0", "xhi": f"xplane {LX}",
         "zlo": "zplane 0.0", "zhi": f"zplane {LZ}"}

GRAVITY = """# included by in.box: gravity along -y
variable        g equal 9.81
fix             gravi all gravity ${g} vector 0.0 -1.0 0.0
"""


def deck():
    walls = "\n".join(f"fix             {w} all wall/gran model hertz tangential history "
                      f"primitive type 1 {geom} store_force yes" for w, geom in WALLS.items())
    forces = " ".join(f"f_force_{w}[{k}]" for w in WALLS for k in (1, 2, 3))
    return f"""# stressgrid fixture (tests/data/liggghts_primitive/README.md): a bed in a box of
# primitive walls, one fix per wall with store_force yes; gravity along -y (included)
atom_style      granular
atom_modify     map array
boundary        f f f
newton          off
communicate     single vel yes
units           si

region          domain block -0.001 {LX + 0.001} -0.001 {LY} -0.001 {LZ + 0.001} units box
create_box      1 domain
neighbor        0.0003 bin
neigh_modify    delay 0

fix             m1 all property/global youngsModulus peratomtype 5.e7
fix             m2 all property/global poissonsRatio peratomtype 0.25
fix             m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix             m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style      gran model hertz tangential history
pair_coeff      * *
timestep        0.00001
include         in.gravity
{walls}

compute         pgl all pair/gran/local
compute         sa all stress/atom pair
compute         ssum all reduce sum c_sa[1] c_sa[2] c_sa[3] c_sa[4] c_sa[5] c_sa[6]

fix             pts1 all particletemplate/sphere 15485863 atom_type 1 density constant 2650 radius constant {R}
fix             pdd1 all particledistribution/discrete 32452843 1 pts1 1.0
region          ins block {1.1 * R} {LX - 1.1 * R} {1.1 * R} {LY - 0.002} {1.1 * R} {LZ - 1.1 * R} units box
fix             ins all insert/pack seed 32452867 distributiontemplate pdd1 maxattempt 500 &
                insert_every once overlapcheck yes all_in yes vel constant 0. 0. 0. &
                region ins particles_in_region {N}
fix             integr all nve/sphere

variable        s1 equal c_ssum[1]
variable        s2 equal c_ssum[2]
variable        s3 equal c_ssum[3]
variable        s4 equal c_ssum[4]
variable        s5 equal c_ssum[5]
variable        s6 equal c_ssum[6]
fix             pstress all print {EVERY} "$(step) ${{s1}} ${{s2}} ${{s3}} ${{s4}} ${{s5}} ${{s6}}" file stress.txt screen no title "# step, pair stress x volume summed over atoms (compute stress/atom pair; xx yy zz xy xz yz, Pa m^3)"
dump            datoms all custom {EVERY} atoms.*.dump id type x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz radius mass {forces}
dump_modify     datoms format "%d %d{' %.17g' * (17 + 3 * len(WALLS))}"
dump            dpairs all local {EVERY} pairs.*.dump {' '.join(f'c_pgl[{k}]' for k in range(1, NPAIR + 1))}
dump_modify     dpairs format "{' '.join(['%.17g'] * NPAIR)}"
thermo          {EVERY}
run             {STEPS}
"""


def main():
    for f in list(HERE.glob("atoms.*.dump")) + list(HERE.glob("pairs.*.dump")):
        f.unlink()
    (HERE / "in.gravity").write_text(GRAVITY)
    (HERE / "in.box").write_text(deck())
    if "--no-run" in sys.argv:
        return
    # (-screen none crashes this LIGGGHTS in insert/pack: the screen output is discarded here)
    subprocess.run(["/usr/bin/liggghts", "-in", "in.box", "-log", "log.liggghts"], cwd=HERE,
                   check=True, stdout=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
