"""Benchmark: refdem particle-steps per second on a packed bed, against LIGGGHTS (one core).

Run by hand:  .venv/bin/python bench/bench_refdem.py [--n 10000] [--steps 10000] [--liggghts]

The bed (``--bed settled``, the default): n spheres of 1.5 mm deposited by refdem from a lattice
into an open box of 15 x 15 diameters until rest (the issue's rest test, at most 1 s), the paper's
material (E = 4.5e10 Pa, nu = 0.25, rho = 2650, mu = 0.5, xi = 0.55), five walls, gravity,
dt = 5e-7 s. The bed counts as settled for timing at an rms speed below 1e-3 m/s and every unbalanced
force below 0.05 of a weight, or after 0.3 s of deposition. The settled positions are kept in
out/bench/settled_<n>.h5 (made once: about 10 minutes for 10,000 spheres on one core). ``--bed lattice``: a simple cubic lattice with a 1e-4
relative overlap between neighbours (the earlier benchmark). Both engines start from the same
positions at rest without contact history: refdem after a warm-up (compilation excluded);
with --liggghts the positions are written as a data file and LIGGGHTS 3.8 (Debian's `liggghts`)
runs the same steps with the closest model (hertz, tangential history, restitution matching xi,
mesh-free primitive walls). Also reports refdem's cost per particle-step at 1k, 10k and 50k
particles (O(N), lattice beds).
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import refdem

R = 0.0015
MATERIAL = dict(youngs_modulus=4.5e10, poisson_ratio=0.25, density=2650.0, friction=0.5,
                wall_friction=0.5, damping_ratio=0.55)


def packed(n):
    side = int(round(n ** (1 / 3)))
    nx = ny = side
    nz = int(math.ceil(n / (nx * ny)))
    s = 2 * R * (1 - 1e-4)
    idx = np.argwhere(np.ones((nz, ny, nx), bool))[:, ::-1][:n]
    x = R + idx * s
    hi = [R + (nx - 1) * s + R, R + (ny - 1) * s + R, R + nz * s + 4 * R]
    return x, hi


ROOT = Path(__file__).resolve().parents[1]
SETTLED = {}


def settled(n):
    """Positions of n spheres settled by refdem (cached under out/bench/), and the box top."""
    import stressgrid as sg

    path = ROOT / "out" / "bench" / f"settled_{n}.h5"
    if not path.exists():
        side = 15 * 2 * R
        per = int((side - 2.04 * R) // (2.04 * R)) + 1
        height = (math.ceil(n / per ** 2) + 1) * 2.04 * R + 0.002
        case = {"material": MATERIAL,
                "particles": {"count": n, "radius": R, "seed": 11, "placement": "lattice",
                              "region": {"lo": [0.0, 0.0, 0.0], "hi": [side, side, height]}},
                "container": {"lo": [0.0, 0.0, 0.0], "hi": [side, side, height],
                              "walls": ["x-", "x+", "y-", "y+", "z-"]},
                # settled enough for timing: every contact lasting, nothing flying
                "run": {"dt": 5e-7, "until_rest": True, "rest_speed": 1e-3, "rest_force": 0.05,
                        "max_time": 0.3, "check_every": 2000},
                "output": {"frames": False, "checkpoint_every": 100000}}
        out = path.parent / f"settle_{n}"
        print(f"settling {n} spheres once (cached in {path})")
        ck = out / "checkpoint.h5"
        if ck.exists():                   # an earlier settling was stopped: continue it
            ck = ck.rename(out / "checkpoint.before_restart.h5")
            sim = refdem.Simulation.from_checkpoint(ck, refdem.config.from_dict(case),
                                                    out_dir=out, overwrite=True)
        else:
            sim = refdem.Simulation.from_config(case, out_dir=out, overwrite=True)
        result = sim.run()
        print(f"settled: {result.steps} steps, t = {result.time:.3f} s, at rest: "
              f"{result.at_rest}")
        (out / "final.h5").rename(path)
    snap = sg.read(path)
    order = np.argsort(snap.ids)
    x = np.ascontiguousarray(snap.x[order])
    side = 15 * 2 * R
    # the settled bed presses on its walls by overlaps of about 1e-8 m; both engines start with
    # the walls moved out to just touch (they close again within the first steps)
    lo = np.minimum(0.0, x.min(axis=0) - R) - 1e-12
    hi = [max(side, float(x[:, 0].max()) + R) + 1e-12, max(side, float(x[:, 1].max()) + R) +
          1e-12, float(x[:, 2].max()) + 4 * R]
    return x, (lo.tolist(), hi)


def settled_tiled(n, base=10_000):
    """n settled spheres (a multiple of ``base``): copies of the settled base bed side by side
    along x, every other one mirrored, without the walls between them. Mirrored, each particle
    that pressed on the removed wall meets its own image, which pushes back along x as the wall
    did. Positions and the container (lo, hi)."""
    if n % base:
        raise SystemExit(f"--bed settled with --n {n}: use a multiple of {base}")
    x, (lo, hi) = settled(base)
    width = hi[0] - lo[0]
    mirror = x * np.array([-1.0, 1.0, 1.0]) + np.array([lo[0] + hi[0], 0.0, 0.0])
    k = n // base
    tiles = np.concatenate([(mirror if i % 2 else x) + np.array([i * width, 0.0, 0.0])
                            for i in range(k)])
    return np.ascontiguousarray(tiles), (lo, [lo[0] + k * width, hi[1], hi[2]])


def make(n, dt=5e-7, bed="lattice"):
    if bed == "settled":
        if n not in SETTLED:
            SETTLED[n] = settled(n)
        x, (lo, hi) = SETTLED[n]
    else:
        x, hi = packed(n)
        lo = [0.0, 0.0, 0.0]
    # the lattice touches the walls exactly (no initial wall overlap)
    sim = refdem.Simulation.from_state(
        x, np.full(len(x), R), material=MATERIAL,
        container=dict(lo=lo, hi=hi, walls=["x-", "x+", "y-", "y+", "z-"]),
        run=dict(dt=dt, steps=1), progress=False)
    return sim


def time_refdem(n, steps, bed="lattice"):
    warm = make(200)
    warm.advance(10)
    sim = make(n, bed=bed)
    sim.advance(100)                 # let the contacts form
    t = time.perf_counter()
    sim.advance(steps)
    dt = time.perf_counter() - t
    contacts = int(sim.counts[0]) + int(sim.counts[1])
    return sim, dt, contacts


DECK = """
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
hard_particles yes
read_data {data}
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype {E}
fix m2 all property/global poissonsRatio peratomtype {nu}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {e}
fix m4 all property/global coefficientFriction peratomtypepair 1 {mu}
pair_style gran model hertz tangential history
pair_coeff * *
timestep {dt}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix wz all wall/gran model hertz tangential history primitive type 1 zplane {zlo}
fix wx1 all wall/gran model hertz tangential history primitive type 1 xplane {xlo}
fix wx2 all wall/gran model hertz tangential history primitive type 1 xplane {xhi}
fix wy1 all wall/gran model hertz tangential history primitive type 1 yplane {ylo}
fix wy2 all wall/gran model hertz tangential history primitive type 1 yplane {yhi}
fix integr all nve/sphere
thermo 100000
run 100
run {steps}
"""


def time_liggghts(sim, steps, bed="lattice"):
    exe = shutil.which("liggghts")
    if exe is None:
        return None
    xi = MATERIAL["damping_ratio"]
    b = xi * math.sqrt(6 / 5)
    e = math.exp(-math.pi * b / math.sqrt(1 - b * b))
    with tempfile.TemporaryDirectory() as d:
        data = Path(d) / "bed.data"
        fresh = make(sim.n, bed=bed)
        fresh.write_data_file(data)
        deck = Path(d) / "in.bench"
        deck.write_text(DECK.format(data=data, skin=0.2 * R, E=MATERIAL["youngs_modulus"],
                                    nu=MATERIAL["poisson_ratio"], e=e, mu=MATERIAL["friction"],
                                    dt=5e-7, xhi=fresh.box_hi[0], yhi=fresh.box_hi[1],
                                    xlo=fresh.box_lo[0], ylo=fresh.box_lo[1],
                                    zlo=fresh.box_lo[2],
                                    steps=steps))
        t = time.perf_counter()
        r = subprocess.run([exe, "-in", str(deck), "-log", str(Path(d) / "log")], cwd=d,
                           capture_output=True, text=True)
        total = time.perf_counter() - t
        log = (Path(d) / "log").read_text() if (Path(d) / "log").exists() else r.stdout
    loop = [float(line.split()[3]) for line in log.splitlines() if line.startswith("Loop time of")]
    if r.returncode != 0 or len(loop) < 2:
        print("LIGGGHTS failed:", r.stdout[-2000:], r.stderr[-2000:])
        return None
    return loop[-1], total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--liggghts", action="store_true")
    ap.add_argument("--scaling", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs each")
    ap.add_argument("--bed", choices=("settled", "lattice"), default="settled")
    args = ap.parse_args()
    if args.bed == "settled":
        SETTLED[args.n] = settled(args.n)
    runs, results = [], []
    for _ in range(args.repeat):           # alternate the engines: the VM's speed drifts
        runs.append(time_refdem(args.n, args.steps, args.bed))
        if args.liggghts:
            results.append(time_liggghts(runs[-1][0], args.steps, args.bed))
    sim, dt, contacts = min(runs, key=lambda r: r[1])
    rate = sim.n * args.steps / dt
    print(f"refdem ({args.bed} bed): {sim.n} spheres, {contacts / sim.n:.2f} contacts per particle, "
          f"{args.steps} steps in {dt:.2f} s = {rate:.3g} particle-steps/s (best of "
          f"{args.repeat}; all: {', '.join(f'{sim.n * args.steps / r[1]:.3g}' for r in runs)})")
    if args.liggghts:
        results = [r for r in results if r is not None]
        if results:
            loop, total = min(results)
            lrate = sim.n * args.steps / loop
            print(f"LIGGGHTS 3.8: {args.steps} steps in {loop:.2f} s (loop time) = "
                  f"{lrate:.3g} particle-steps/s (best of {len(results)}; all: "
                  f"{', '.join(f'{sim.n * args.steps / r[0]:.3g}' for r in results)}); "
                  f"refdem / LIGGGHTS = {rate / lrate:.2f}")
            pairs = [sim.n * args.steps / r[1] / (sim.n * args.steps / q[0])
                     for r, q in zip(runs, results)]
            print(f"  run by run (refdem / LIGGGHTS, alternated): "
                  f"{', '.join(f'{x:.2f}' for x in pairs)}")
    if args.scaling:
        for n in (1000, 10_000, 50_000):
            s, t, _ = time_refdem(n, max(200, 2_000_000 // n))
            steps = max(200, 2_000_000 // n)
            print(f"  n = {s.n:6d}: {t / (s.n * steps) * 1e9:.1f} ns per particle-step")


if __name__ == "__main__":
    main()
