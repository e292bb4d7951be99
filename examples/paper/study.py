"""The paper's study with refdem + stressgrid, as cases that anyone can rerun (issue 8).

    .venv/bin/python examples/paper/study.py all                 # everything, then report, figures
    .venv/bin/python examples/paper/study.py list                # the cases and their status
    .venv/bin/python examples/paper/study.py run table2          # a group (table2, table3, sec9)
    .venv/bin/python examples/paper/study.py run table2-68       # one case
    .venv/bin/python examples/paper/study.py report              # the tables, from what has run
    .venv/bin/python examples/paper/study.py figures             # the PNGs in docs/figures

Runs are resumable: a finished case (``final.h5`` and ``run.txt``, at rest or at its time cap)
is not run again (``--force`` reruns it); a stopped one continues from its checkpoint. Outputs go
under ``out/paper/<case>/`` (ignored by git); ``report`` writes CSV tables to ``out/paper/`` and
prints them as markdown. docs/reproduction.md sets every result beside the paper's.

Cases (see ``cases()``):
- ``table2-N``: monodisperse spheres of 1.5 mm (N = 68 ... 3456), the paper's material (Table 1:
  E = 4.5e10 Pa, nu = 0.25, rho = 2650, mu = 0.5, xi = 0.55), dt = 5e-7 s, deposited from a
  lattice into an open-top box until rest. The 1,536 case is the paper's (3 x 3 x 12 cm); the
  others use a square base of about sqrt(N / 1536) times its 3 cm side (the paper does not give
  their containers).
- ``table3-N``: polydisperse ellipsoids at the reduced stiffness E = 1e7 Pa (and one at the
  paper's); ``table6-7200``: examples/deposit_7200.toml on 2 MPI ranks;
- ``soft-1536`` and ``sec9-*``: the 1,536 bed at E = 1e7 Pa, lifted, without wall friction,
  without friction, and the four particle shapes; ``sec8-collapse``: a column collapsing into a
  wide box; ``fig17-pluviation``: spheres raining into a box, a frame every 0.01 s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "paper"
TABLE2 = (68, 153, 600, 1176, 1536, 2400, 3456)

# the paper's Table 2 RAI (percent): Weber, Bagi
PAPER_TABLE2 = {68: (15.1, 8.03e-05), 153: (2.2, 2.33e-03), 600: (2.2, 5.29e-05),
                1176: (1.1, 1.74e-05), 1536: (5.2, 2.71e-02), 2400: (4.0, 2.94e-04),
                3456: (1.7, 2.07e-03)}


# the paper's Table 3 RAI (percent): Weber, Bagi, by its assemblies' sizes
PAPER_TABLE3 = {70: (3.9, 0.28), 180: (30.0, 2.47e-3), 480: (20.3, 3.29e-3),
                1070: (6.3, 9.05e-3), 1904: (4.8, 2.23e-2), 2975: (6.3, 2.37e-2)}


def toml(tables):
    """TOML text of {table: {key: value}} (scalars, lists and inline tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)
    return "".join(f"[{t}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in kv.items()) + "\n"
                   for t, kv in tables.items())


PAPER_E, PAPER_DT = 4.5e10, 5e-7       # Table 1's stiffness and our dt at it (0.25 T_Rayleigh)
SOFT_E = 1e7                           # the reduced stiffness (see docs/reproduction.md)


def bed(n, side, *, radius=0.0015, E=PAPER_E, dt=PAPER_DT, friction=0.5, wall_friction=0.5,
        lift=0.0, shape="sphere", aspect=None, rolling=0.0, column=None, max_time=2.0,
        every=0, grid=(1, 1, 1), seed=7, height=None):
    """A deposition case: n particles on a jittered lattice, dropped into an open-top box of
    base ``side`` (x, y) until rest. ``column`` = (x0, x1) starts the particles in a narrower
    column of the box (the collapse). ``radius`` is a value or a [min, max] range (the largest
    semi-axis for ellipsoids)."""
    sx, sy = side
    rx0, rx1 = column if column is not None else (0.0, sx)
    rmax = max(radius) if isinstance(radius, (list, tuple)) else radius
    spacing = 2.04 * rmax
    per = [int((w - spacing) // spacing) + 1 for w in (rx1 - rx0, sy)]
    if height is None:
        height = (math.ceil(n / (per[0] * per[1])) + 1) * spacing + 0.002
    particles = {"count": n, "radius": list(radius) if isinstance(radius, tuple) else radius,
                 "seed": seed, "placement": "lattice",
                 "region": {"lo": [rx0, 0.0, 0.0], "hi": [rx1, sy, round(height, 6)]}}
    if lift:
        particles["lift"] = lift
    if shape != "sphere":
        particles.update(shape=shape, aspect=list(aspect))
    material = {"youngs_modulus": E, "poisson_ratio": 0.25, "density": 2650.0,
                "friction": friction, "wall_friction": wall_friction, "damping_ratio": 0.55}
    if rolling:
        material["rolling_damping"] = rolling
    output = {"frames": every > 0}
    if every:
        output["every"] = every
    output["checkpoint_every"] = max(int(0.1 / dt), 1)
    return toml({
        "material": material, "particles": particles,
        "container": {"lo": [0.0, 0.0, 0.0], "hi": [sx, sy, round(height + lift, 6)],
                      "walls": ["x-", "x+", "y-", "y+", "z-"]},
        "run": {"dt": dt, "until_rest": True, "rest_speed": 1e-4, "rest_force": 1e-3,
                "max_time": max_time, "check_every": 2000},
        "output": output, "grid": {"shape": list(grid)}})


# realisations: every Table 2 size up to 1,536 and every Table 3 size is also run with these
# lattice seeds (the first realisation is seed 7, the cases without a suffix)
SEEDS = (11, 12, 13, 14)
SEEDED2 = (68, 153, 600, 1176, 1536)
# larger sizes with three realisations (seeds 7, 11, 12)
FEW_SEEDS = (11, 12)
FEW2 = (2400, 3456)


def table2_case(n, E=PAPER_E, dt=PAPER_DT, **kw):
    """The case text of the Table 2 bed of n spheres (the 1,536 one in a 3 x 3 x 12 cm box, our
    choice: the paper gives no container; the lattice fills it from the floor up)."""
    if n == 1536:
        return bed(n, (0.03, 0.03), E=E, dt=dt, height=0.12, **kw)
    side = round(max(3, round(10 * math.sqrt(n / 1536))) * 0.003, 6)
    return bed(n, (side, side), E=E, dt=dt, **kw)


# Table 3: polydisperse ellipsoids (semi-axes a in 1.0-2.5 mm, b = 0.8 a, c = 0.6 a: the paper's
# "ellipsoid-1"), at the reduced stiffness, with the rolling damping ellipsoids need to come to
# rest (docs/refdem.md); base side grows as sqrt(N) from 3 cm for 500
TABLE3 = (70, 180, 480, 1070, 1904, 2975)
SEEDED3 = (70, 180, 480, 1070)
FEW3 = (1904, 2975)
SOFT_DT = 1e-5                         # 0.19 of the smallest Rayleigh time at SOFT_E


def table3_case(n, E=SOFT_E, dt=SOFT_DT, max_time=3.0, seed=7):
    side = round(max(0.012, 0.03 * math.sqrt(n / 500)), 4)
    return bed(n, (side, side), radius=(0.001, 0.0025), shape="ellipsoid", aspect=(0.8, 0.6),
               rolling=0.02, E=E, dt=dt, max_time=max_time, seed=seed)


# Section 9's shapes: sphere (1:1:1), ellipsoid-1 (1:0.8:0.6), -2 (1:0.8:0.4), -3 (1:0.6:0.4),
# largest semi-axis 2 mm, in a 2.4 x 2.4 cm box (six long axes), at the reduced stiffness. The
# counts give every bed the same solid volume as 400 spheres (so beds about 4 cm deep)
# a frame every 0.02 s in the Section 9.1-9.2 cases (Fig. 26's displacements)
SEC9_EVERY = 2000
SHAPES = {"sphere": None, "e1": (0.8, 0.6), "e2": (0.8, 0.4), "e3": (0.6, 0.4)}
DOME_GRID = (3, 3, 6)


def shape_case(kind):
    aspect = SHAPES[kind]
    n = 400 if aspect is None else round(400 / (aspect[0] * aspect[1]))
    kw = dict(shape="ellipsoid", aspect=aspect, rolling=0.02) if aspect else {}
    return bed(n, (0.024, 0.024), radius=0.002, E=SOFT_E, dt=SOFT_DT, max_time=3.0,
               grid=DOME_GRID, **kw)


def cases():
    out = {f"table2-{n}": table2_case(n) for n in TABLE2}
    out.update({f"table3-{n}": table3_case(n) for n in TABLE3})
    # the other realisations (seeds) of the smaller sizes: table2-68-s11 ...
    out.update({f"table2-{n}-s{k}": table2_case(n, seed=k) for n in SEEDED2 for k in SEEDS})
    out.update({f"table3-{n}-s{k}": table3_case(n, seed=k) for n in SEEDED3 for k in SEEDS})
    out.update({f"table2-{n}-s{k}": table2_case(n, seed=k) for n in FEW2 for k in FEW_SEEDS})
    out.update({f"table3-{n}-s{k}": table3_case(n, seed=k) for n in FEW3 for k in FEW_SEEDS})
    # one ellipsoid bed at the paper's stiffness: the reduction does not change the conclusion
    out["table3-70-stiff"] = table3_case(70, E=PAPER_E, dt=2e-7, max_time=1.5)
    # Table 6 / Fig. 10 / Figs. 17-18: the paper's 7,200-sphere deposition with its 3 x 3 x 4
    # compute grid, under MPI, a frame every 0.01 s
    # (with a 2 s cap: at the example's 1 s it was not quite at rest)
    out["table6-7200"] = (ROOT / "examples" / "deposit_7200.toml").read_text().replace(
        "max_time = 1.0 ", "max_time = 2.0 ")
    # Section 9, at the reduced stiffness; soft-1536 is Table 2's 1,536 bed at SOFT_E and the
    # base the lift and friction cases are set beside
    soft = dict(E=SOFT_E, dt=SOFT_DT, grid=DOME_GRID, every=SEC9_EVERY)
    out["soft-1536"] = table2_case(1536, **soft)
    out["sec9-lift"] = table2_case(1536, lift=0.05, **soft)
    out["sec9-no-wall-friction"] = table2_case(1536, wall_friction=0.0, **soft)
    out["sec9-frictionless"] = table2_case(1536, friction=0.0, wall_friction=0.0, **soft)
    out.update({f"sec9-shape-{k}": shape_case(k) for k in SHAPES})
    # Figs. 17-18: pluviation: 3,000 spheres at random in a tall column (solid fraction about
    # 0.1, up to 0.5 m) rain into the 3 x 3 cm box, so the packed layer grows as they land;
    # E = 1e9 Pa keeps the impact overlaps (about 3 m/s) near 3 % of the radius; a frame
    # every 0.01 s
    out["fig17-pluviation"] = toml({
        "material": {"youngs_modulus": 1e9, "poisson_ratio": 0.25, "density": 2650.0,
                     "friction": 0.5, "wall_friction": 0.5, "damping_ratio": 0.55},
        "particles": {"count": 3000, "radius": 0.0015, "seed": 7, "placement": "random",
                      "region": {"lo": [0.0, 0.0, 0.02], "hi": [0.03, 0.03, 0.5]}},
        "container": {"lo": [0.0, 0.0, 0.0], "hi": [0.03, 0.03, 0.5],
                      "walls": ["x-", "x+", "y-", "y+", "z-"]},
        "run": {"dt": 2e-6, "until_rest": True, "rest_speed": 1e-4, "rest_force": 1e-3,
                "max_time": 1.5, "check_every": 2000},
        "output": {"every": 5000, "checkpoint_every": 50000}, "grid": {"shape": [3, 3, 6]}})
    # Section 8.2: constrained collapse: 3,072 spheres from a 3 cm column in the middle of a
    # 12 cm wide box, a frame every 0.02 s
    out["sec8-collapse"] = bed(3072, (0.12, 0.03), column=(0.045, 0.075), E=SOFT_E, dt=SOFT_DT,
                               max_time=2.0, every=2000, grid=(5, 1, 6))
    return out


# cases run under MPI on this many ranks (stress computed while running, per rank, reduced)
MPI_RANKS = {"table6-7200": 2}


def info_of(name):
    run = OUT / name / "run.txt"
    return dict(line.split(maxsplit=1) for line in run.read_text().splitlines()) \
        if run.exists() else {}


def status(name):
    if not (OUT / name / "final.h5").exists() or not (OUT / name / "run.txt").exists():
        return "stopped (resumable)" if (OUT / name / "checkpoint.h5").exists() else "not run"
    return "at rest" if info_of(name).get("at_rest") == "True" else "ran, not at rest"


def run_case(name, text, force=False, quiet=False):
    """Run one case, or continue it from its checkpoint when an earlier run was stopped. A
    finished case (at rest, or at its max_time) is not rerun without ``force``."""
    import refdem

    st = status(name)
    case = refdem.config.from_dict(tomllib.loads(text), source=f"{name}.toml")
    d = OUT / name
    # a run that stopped at its time cap continues when the case's cap has been raised
    longer = st == "ran, not at rest" and case.run.max_time is not None and \
        case.run.max_time > float(info_of(name)["time"]) + 0.5 * case.run.dt
    if st in ("at rest", "ran, not at rest") and not force and not longer:
        print(f"{name}: done already ({st}); skipped", file=sys.stderr)
        return
    d.mkdir(parents=True, exist_ok=True)
    (d / "case.toml").write_text(text)
    restart = None
    if (st == "stopped (resumable)" or longer) and not force and (d / "checkpoint.h5").exists():
        # keep the earlier run's files: the restart writes its own
        k = 1 + len(list(d.glob("run.before_restart*.txt")))
        tag = "before_restart" if k == 1 else f"before_restart{k}"
        for f in ("frames.h5", "checkpoint.h5", "energy.csv", "grid_stress.csv", "run.txt"):
            if (d / f).exists():
                stem, ext = f.rsplit(".", 1)
                (d / f).rename(d / f"{stem}.{tag}.{ext}")
        restart = d / f"checkpoint.{tag}.h5"
        print(f"{name}: continuing from its checkpoint", file=sys.stderr)
    t = time.perf_counter()
    if name in MPI_RANKS:
        import subprocess

        mpiexec = Path(sys.executable).with_name("mpiexec")
        cmd = [str(mpiexec), "-n", str(MPI_RANKS[name]), sys.executable, "-m", "mpi4py", "-m",
               "refdem", "run", str(d / "case.toml"), "--out", str(d), "--force"] + \
            (["--quiet"] if quiet else []) + (["--restart", str(restart)] if restart else [])
        subprocess.run(cmd, check=True)
        print(f"{name}: {MPI_RANKS[name]} ranks, {status(name)}, "
              f"{time.perf_counter() - t:.0f} s wall", file=sys.stderr)
        return
    if restart is not None:
        sim = refdem.Simulation.from_checkpoint(restart, case, out_dir=d, progress=not quiet,
                                                overwrite=True)
    else:
        sim = refdem.Simulation(case, out_dir=d, progress=not quiet, overwrite=True)
    result = sim.run()
    print(f"{name}: {sim.n} particles, {result.steps} steps, t = {result.time:.3f} s, "
          f"{'at rest' if result.at_rest else 'NOT at rest'}, {time.perf_counter() - t:.0f} s "
          f"wall", file=sys.stderr)


RESULTS = ROOT / "examples" / "paper" / "results"


def expected_wall(name, text):
    """The wall time (s) a case is expected to take: its last run's, from the committed
    provenance, or else from its size (1.4e-7 s a sphere-step, 1.2e-6 s an ellipsoid-step, 0.6 s
    of simulated time to rest)."""
    import json

    prov = RESULTS / "provenance.json"
    if prov.exists():
        known = json.loads(prov.read_text()).get("cases", {}).get(name)
        if known and known.get("wall_s"):
            return float(known["wall_s"])
    c = tomllib.loads(text)
    n = c["particles"]["count"]
    per = 1.2e-6 if c["particles"].get("shape") == "ellipsoid" else 1.4e-7
    return n * per * min(0.6, c["run"].get("max_time", 0.6)) / c["run"]["dt"]


def run_many(names, all_cases, jobs, force=False):
    """Run the cases ``names``, ``jobs`` at a time, each in its own process (a case on several
    MPI ranks alone), with a progress line every 30 s and after each case: cases done, running,
    elapsed time and an estimate of the time left (from :func:`expected_wall`)."""
    import subprocess

    todo = [n for n in names if force or not finished(n)]
    cost = {n: expected_wall(n, all_cases[n]) for n in todo}
    running = {}
    t0 = time.perf_counter()
    done = 0
    last = 0.0
    OUT.mkdir(parents=True, exist_ok=True)

    def line():
        now = time.perf_counter() - t0
        left = sum(cost[n] for n in todo) + sum(
            max(cost[n] - (time.perf_counter() - t), 0.0) for n, (_, t) in running.items())
        print(f"study: {done}/{done + len(todo) + len(running)} cases done, {len(running)} "
              f"running, {now / 60:.1f} min elapsed, about {left / max(jobs, 1) / 60:.0f} min "
              f"left", file=sys.stderr, flush=True)

    while todo or running:
        for n, (proc, _) in list(running.items()):
            if proc.poll() is not None:
                del running[n]
                done += 1
                if proc.returncode != 0:
                    print(f"study: {n} failed (exit {proc.returncode}); see "
                          f"{OUT / n / 'study.log'}", file=sys.stderr)
                line()
        width = sum(MPI_RANKS.get(n, 1) for n in running)
        while todo and (not running or width + MPI_RANKS.get(todo[0], 1) <= jobs):
            n = todo.pop(0)
            (OUT / n).mkdir(parents=True, exist_ok=True)
            log = open(OUT / n / "study.log", "w")
            cmd = [sys.executable, str(Path(__file__).resolve()), "--out", str(OUT), "run", n,
                   "--quiet"] + (["--force"] if force else [])
            running[n] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT),
                          time.perf_counter())
            width += MPI_RANKS.get(n, 1)
        if time.perf_counter() - last > 30.0:
            line()
            last = time.perf_counter()
        time.sleep(1.0)


def finished(name):
    return status(name) in ("at rest", "ran, not at rest")


def run_times(name):
    """Simulated time and wall time, the wall time of an earlier run it continued included."""
    info = info_of(name)
    wall = float(info["wall_seconds"])
    for before in (OUT / name).glob("run.before_restart*.txt"):
        wall += float(dict(line.split(maxsplit=1) for line in
                           before.read_text().splitlines())["wall_seconds"])
    return float(info["time"]), wall


def column_tops(snap, lo, hi, shape):
    """The top (highest particle top) of each grid column, (nx, ny)."""
    import numpy as np

    nx, ny = shape[0], shape[1]
    ix = np.clip(((snap.x[:, 0] - lo[0]) / (hi[0] - lo[0]) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((snap.x[:, 1] - lo[1]) / (hi[1] - lo[1]) * ny).astype(int), 0, ny - 1)
    top = np.full((nx, ny), lo[2])
    np.maximum.at(top, (ix, iy), snap.x[:, 2] + snap.semi[:, 0])
    return top


def dome_ratio(snap, shape=DOME_GRID, at=(0.3, 0.4, 0.5, 0.6, 0.7, 0.8)):
    """The dome measure: sigma_zz of the central column over the mean sigma_zz of the columns
    at the middle of each side wall, both at the same depth below their own column's top,
    linearly interpolated between cell centres, averaged over the depths ``at`` times the
    lowest side column's height. Above 1: a dome (the centre carries more); 1: layers parallel
    to the surface."""
    import numpy as np

    import stressgrid as sg

    lo, hi = snap.extent()
    field = sg.grid_stress(snap, "bagi", shape, bounds=(lo, hi))
    szz, zc = field.component("zz"), field.centers[..., 2]
    top = column_tops(snap, lo, hi, shape)
    nx, ny = shape[0], shape[1]
    centre = (nx // 2, ny // 2)
    sides = [(0, ny // 2), (nx - 1, ny // 2)] + ([(nx // 2, 0), (nx // 2, ny - 1)] if ny > 1
                                                 else [])
    depth = np.asarray(at) * min(top[c] - lo[2] for c in sides)

    def value(c):
        d = top[c] - zc[c]
        keep = (d > 0) & (field.count[c] > 0)
        order = np.argsort(d[keep])
        return np.interp(depth, d[keep][order], szz[c][keep][order])

    side = np.mean([value(c) for c in sides], axis=0)
    return float(np.mean(value(centre) / side))


def wall_share(snap):
    """The share of the bed's weight carried by the side walls (their friction: Janssen)."""
    import numpy as np

    g = np.asarray(snap.gravity, float)
    weight = float(np.sum(snap.mass)) * np.linalg.norm(g)
    up = -g / np.linalg.norm(g)
    side = np.array([label != "z-" for label in snap.wall_label.tolist()], bool)
    return float(np.sum(snap.wall_force[side] @ up) / weight)


def bed_measures(name, shape=DOME_GRID):
    """Whole-bed Bagi stress (Pa), K0, dome ratio, Bagi RAI, largest overlap / smallest semi-axis."""
    import numpy as np

    import stressgrid as sg

    snap = sg.read(OUT / name / "final.h5")
    s = sg.stress(snap, "bagi")
    over = float("nan")
    if snap.overlap is not None and len(snap.overlap):
        over = float(np.max(snap.overlap) / np.min(snap.semi))
    elif snap.rot is None and len(snap.contact_i):              # spheres: from the positions
        gap = np.linalg.norm(snap.x[snap.contact_i] - snap.x[snap.contact_j], axis=1)
        over = float(np.max(snap.semi[snap.contact_i, 0] + snap.semi[snap.contact_j, 0] - gap) /
                     np.min(snap.semi))
    sim_s, wall_s = run_times(name)
    return {"case": name, "particles": snap.n_particles, "status": status(name),
            "s_zz": s[2, 2], "s_yy": s[1, 1], "s_xx": s[0, 0], "k0": float(sg.k0(s)),
            "dome": dome_ratio(snap, shape), "walls": wall_share(snap), "bagi_rai_pct": 100 * float(sg.rai(s)),
            "weber_rai_pct": 100 * float(sg.rai(sg.stress(snap, "weber"))),
            "max_overlap": over, "simulated_s": sim_s, "wall_s": wall_s}


# the paper's Table 4 RAI (percent) on its 1,536 bed
PAPER_TABLE4 = {"bagi": 0.028, "weber": 5.2, "drescher": 94.7}


def table6():
    """The per-grid Bagi tensors of the MPI run's 3 x 3 x 4 grid at rest: the central and an
    edge column, top to bottom, the RAI of every grid, and whether s_zz grows with depth."""
    import numpy as np
    import pandas as pd

    name = "table6-7200"
    if not finished(name):
        return
    g = pd.read_csv(OUT / name / "grid_stress.csv")
    g = g[g["step"] == g["step"].max()]
    info = info_of(name)
    sim_s, wall_s = run_times(name)
    print(f"\nTable 6 (7,200 spheres, 3 x 3 x 4 grid computed while running on "
          f"{info.get('ranks', '?')} ranks; {status(name)} after {sim_s:.3f} s "
          f"simulated, {wall_s:.0f} s wall)")
    print("| grid | column | s_xx | s_yy | s_zz | s_xy | s_xz | s_yz | RAI % |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    labels = {3: "top", 2: "mid-top", 1: "mid-bottom", 0: "bottom"}
    for col, (ix, iy) in (("central", (1, 1)), ("edge", (0, 1))):
        c = g[(g["ix"] == ix) & (g["iy"] == iy)].sort_values("iz", ascending=False)
        for _, r in c.iterrows():
            print(f"| {labels[int(r['iz'])]} | {col} | {r['s_xx']:.1f} | {r['s_yy']:.1f} | "
                  f"{r['s_zz']:.1f} | {r['s_xy']:.2f} | {r['s_xz']:.2f} | {r['s_yz']:.2f} | "
                  f"{100 * r['rai']:.2e} |")
    worst = g["rai"].max()
    grows = all(np.all(np.diff(c.sort_values("iz")["s_zz"].to_numpy()) > 0)
                for _, c in g.groupby(["ix", "iy"]))
    print(f"\nlargest RAI over the 36 grids: {100 * worst:.2e} %; s_zz grows with depth in every "
          f"column: {grows}")


# Table 7: the paper's grids on its 7k bed, and its 50k bed's coarser-to-finer set
SWEEP_7K = ((1, 1, 1), (3, 3, 3), (5, 5, 5))
SWEEP_FINE = ((3, 3, 5), (5, 5, 7), (7, 7, 13))


def table7():
    """The stress of the central grid for each grid shape (the paper's Table 7), on the 7,200
    bed, from the final state; and the additive check (cells' volume mean = whole bed)."""
    import stressgrid as sg

    name = "table6-7200"
    if not finished(name):
        return None
    snap = sg.read(OUT / name / "final.h5")
    t = sg.sweep(snap, "bagi", SWEEP_7K + SWEEP_FINE)
    t.to_csv(OUT / "table7.csv", index=False)
    print(f"\nTable 7 (7,200 bed, {status(name)}, Bagi, the grid cell holding the bed's centre; Pa)")
    print("| grid | cell size mm | particles in cell | s_xx | s_yy | s_zz | s_xz | s_yz | "
          "RAI % | cells' mean vs whole bed |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for _, r in t.iterrows():
        print(f"| {r['shape']} | {1e3 * r['cell_dx']:.1f} x {1e3 * r['cell_dy']:.1f} x "
              f"{1e3 * r['cell_dz']:.1f} | {r['count']} | {r['s_xx']:.1f} | {r['s_yy']:.1f} | "
              f"{r['s_zz']:.1f} | {r['s_xz']:.2f} | {r['s_yz']:.2f} | {100 * r['rai']:.1e} | "
              f"{r['whole_region_check']:.1e} |")
    return t


# the paper's Table 6 (Pa): s_xx, s_yy, s_zz of the central and the edge column, top to bottom
PAPER_TABLE6 = {"central": ((-41.7, -41.7, -55.2), (-399, -389, -474), (-631, -597, -1060),
                            (-729, -719, -1380)),
                "edge": ((-61.7, -65.0, -78.0), (-277, -327, -328), (-432, -409, -650),
                         (-563, -567, -911))}
# the paper's Table 7, its 7k bed's central grid (Pa): s_xx, s_yy, s_zz
PAPER_TABLE7 = {"1x1x1": (-320, -318, -468), "3x3x3": (-509, -500, -801),
                "5x5x5": (-525, -473, -1180)}
TABLE6_CASE = "table6-7200"
LEVELS = {3: "top", 2: "mid-top", 1: "mid-bottom", 0: "bottom"}


def table6_rows(name=TABLE6_CASE):
    """Every cell of the 3 x 3 x 4 grid the MPI run computed while running (the last rows of its
    grid_stress.csv: the final state's, or the last frame's for a run older than the final rows),
    with RAI and the skew measure, beside the same grid computed afterwards by stressgrid from
    the state of the same step (the largest component difference, relative to the cell's
    largest)."""
    import numpy as np
    import pandas as pd

    import stressgrid as sg

    if not finished(name):
        return []
    g = pd.read_csv(OUT / name / "grid_stress.csv")
    last = int(g["step"].max())
    g = g[(g["step"] == last) & (g["formula"] == "bagi")]
    # the state of that step: the final one, or the frame written with those rows
    snap = sg.read(OUT / name / "final.h5")
    if int(snap.meta["step"]) != last:
        with sg.open(OUT / name / "frames.h5") as frames:
            snap = next(f for f in frames if int(f.meta["step"]) == last)
    post = sg.grid_stress(snap, "bagi", (3, 3, 4))
    columns = {(1, 1): "central", (0, 1): "edge"}
    rows = []
    for _, r in g.sort_values(["ix", "iy", "iz"]).iterrows():
        ix, iy, iz = int(r["ix"]), int(r["iy"]), int(r["iz"])
        s = np.array([[r[f"s_{a}{b}"] for b in "xyz"] for a in "xyz"])
        gap, scale = np.abs(post.sigma[ix, iy, iz] - s).max(), np.abs(s).max()
        diff = gap / scale if scale > 0 else gap
        rows.append({"case": name, "ix": ix, "iy": iy, "iz": iz, "level": LEVELS[iz],
                     "column": columns.get((ix, iy), ""), "particles": int(r["count"]),
                     **{f"s_{a}{b}": s["xyz".index(a), "xyz".index(b)]
                        for a in "xyz" for b in "xyz"},
                     "rai_pct": 100 * r["rai"], "skew_pct": 100 * r["asymmetry"],
                     "post_diff": diff, "step": int(r["step"])})
    return rows


def table7_rows(name=TABLE6_CASE):
    """The central cell's stress for each grid shape (the paper's Table 7) on the 7,200 bed's
    final state, with the whole-region check (the cells' volume mean against the whole bed)."""
    import stressgrid as sg

    if not finished(name):
        return []
    import numpy as np

    t = sg.sweep(sg.read(OUT / name / "final.h5"), "bagi", SWEEP_7K + SWEEP_FINE)
    keep = ["shape", "cell_dx", "cell_dy", "cell_dz", "count"] + \
        [f"s_{a}{b}" for a in "xyz" for b in "xyz"] + ["rai", "whole_region_check"]
    rows = []
    for _, r in t.iterrows():
        s = np.array([[r[f"s_{a}{b}"] for b in "xyz"] for a in "xyz"])
        rows.append({"case": name, **{k: r[k] for k in keep},
                     "skew_pct": 100 * float(sg.asymmetry(s))})
    return rows


PLUVIATION = "fig17-pluviation"
PLUV_TOP = 0.15          # m: the grids of Figs. 17-18 span the box's footprint up to here


def pluviation(every=1):
    """sigma_zz during pluviation, from the frames of its case (Figs. 17-18): for each frame the
    horizontally averaged sigma_zz profile over the box (1 x 1 x 30 cells up to PLUV_TOP), the height of
    its largest compression and the top of the packed layer (the 99th percentile of the heights
    of particles slower than 0.05 m/s). Writes out/paper/pluviation.csv."""
    import numpy as np
    import pandas as pd

    import stressgrid as sg

    name = PLUVIATION
    path = OUT / name / "frames.h5"
    if not finished(name):
        return None
    case = tomllib.loads((OUT / name / "case.toml").read_text())
    lo, hi = case["container"]["lo"], case["container"]["hi"][:2] + [PLUV_TOP]
    rows = []
    with sg.open(path) as frames:
        for k, snap in enumerate(frames):
            if k % every:
                continue
            f = sg.grid_stress(snap, "bagi", (1, 1, 30), bounds=(lo, hi))
            szz = f.component("zz")[0, 0]
            z = f.centers[0, 0, :, 2]
            slow = np.linalg.norm(snap.v, axis=1) < 0.05
            packed = float(np.percentile(snap.x[slow, 2], 99)) if slow.sum() > 20 else 0.0
            rows.append({"frame": k, "time": float(snap.meta["time"]), "z_max_compression": z[np.argmin(szz)],
                         "max_compression": -float(szz.min()), "top_packed": packed,
                         "rms_speed": float(np.sqrt(np.mean(np.sum(snap.v ** 2, axis=1))))})
    t = pd.DataFrame(rows)
    t.to_csv(OUT / "pluviation.csv", index=False)
    return t


def report():
    """The results files (examples/paper/results/) from the finished runs, printed as the
    document's tables; Tables 6 and 7 (the 7,200 bed) printed when it has run."""
    write_results()
    for name, table in _tables(RESULTS).items():
        try:
            text = table()
        except (FileNotFoundError, KeyError):
            continue
        print(f"\n{name}\n{text}")
    table6()
    table7()



# ---------------------------------------------------------------------------- committed results
# examples/paper/results/: small text files written from the runs by write_results(), each row
# traceable to a case through provenance.json (the case's sha256, the engine version, the run's
# status and times); docs/reproduction.md is rendered from them (render_doc).
FORMULAS = ("weber", "drescher", "bagi", "desaxce", "nicot", "nicot2", "desaxce2")


def _family(name):
    """(family, particles, seed) of a Table 2 / Table 3 case name, else None."""
    parts = name.split("-")
    if parts[0] not in ("table2", "table3") or not parts[1].isdigit():
        return None
    if parts[2:] == ["stiff"]:
        return parts[0] + "-stiff", int(parts[1]), 7
    if len(parts) == 2:
        return parts[0], int(parts[1]), 7
    if len(parts) == 3 and parts[2].startswith("s") and parts[2][1:].isdigit():
        return parts[0], int(parts[1]), int(parts[2][1:])
    return None


def realisation_rows():
    """Every finished Table 2 / Table 3 bed (each seed): the whole-bed RAI and ||skew||/||s|| of
    Weber, Bagi and Drescher (origin at the container's corner), Bagi's s_zz and the dome ratio."""
    import stressgrid as sg

    rows = []
    for name in cases():
        fam = _family(name)
        if fam is None or not finished(name):
            continue
        snap = sg.read(OUT / name / "final.h5")
        t = sg.compare(snap, formulas=["weber", "bagi", "drescher"])
        row = {"case": name, "family": fam[0], "particles": fam[1], "seed": fam[2],
               "status": status(name)}
        for f in ("weber", "bagi", "drescher"):
            row[f"{f}_rai_pct"] = 100 * t.loc[f, "rai"]
            row[f"{f}_skew_pct"] = 100 * t.loc[f, "asymmetry"]
        row["bagi_szz"] = t.loc["bagi", "s_zz"]
        row["weber_szz"] = t.loc["weber", "s_zz"]
        row["dome"] = dome_ratio(snap) if fam[0] == "table2" and fam[1] >= 600 else float("nan")
        row["simulated_s"], row["wall_s"] = run_times(name)
        rows.append(row)
    return rows


def seeds_summary(rows):
    """Mean and standard deviation (ddof 1) over the realisations of each size."""
    import pandas as pd

    t = pd.DataFrame(rows)
    cols = ["weber_rai_pct", "bagi_rai_pct", "drescher_rai_pct", "weber_skew_pct",
            "bagi_skew_pct", "drescher_skew_pct", "bagi_szz", "dome"]
    out = []
    for (fam, n), g in t.groupby(["family", "particles"]):
        r = {"key": f"{fam}-{n}", "family": fam, "particles": n, "realisations": len(g)}
        for c in cols:
            r[f"{c}_mean"] = g[c].mean()
            r[f"{c}_std"] = g[c].std(ddof=1) if len(g) > 1 else float("nan")
        out.append(r)
    return out


def table4_rows(name="table2-1536"):
    import stressgrid as sg

    if not finished(name):
        return []
    t = sg.compare(sg.read(OUT / name / "final.h5"))
    return [{"formula": f, **{c: r[c] for c in ("s_xx", "s_yy", "s_zz", "s_xz", "s_zx")},
             "rai_pct": 100 * r["rai"], "skew_pct": 100 * r["asymmetry"],
             "paper_rai_pct": PAPER_TABLE4.get(f, float("nan"))} for f, r in t.iterrows()]


ORIGIN_CASES = ("table2-68", "table2-153", "table2-1536", "table3-70", "table3-1070")


def origin_rows():
    """Drescher's RAI against its origin o on beds at rest: o at the container's corner, at the
    middle of the floor, at the particles' horizontal centre of mass; and the identity
    Drescher - Bagi = (1/V) sum m (a - g) (x) (x - o), its residual over ||Bagi|| with the
    frame's exact accelerations (round-off) and with a = 0 (what the rest left)."""
    import numpy as np

    import stressgrid as sg

    rows = []
    for name in ORIGIN_CASES:
        if not finished(name):
            continue
        snap = sg.read(OUT / name / "final.h5")
        case = tomllib.loads((OUT / name / "case.toml").read_text())
        hi = np.asarray(case["container"]["hi"], float)
        com = snap.mass @ snap.x / snap.mass.sum()
        lo_e, hi_e = snap.extent()
        vol = float(np.prod(hi_e - lo_e))
        bagi = sg.stress(snap, "bagi")
        acc = sg.kinematics(snap, "data")[0]
        g = np.asarray(snap.gravity, float)
        for where, o in (("corner", np.zeros(3)),
                         ("floor-middle", np.array([hi[0] / 2, hi[1] / 2, 0.0])),
                         ("mass-centre", np.array([com[0], com[1], 0.0]))):
            t = sg.compare(snap, formulas=["drescher", "desaxce2", "bagi"], origin=tuple(o))
            d = sg.stress(snap, "drescher", origin=tuple(o), kinematics="data")
            exact = bagi + np.einsum("p,pa,pb->ab", snap.mass, acc - g, snap.x - o) / vol
            rest = bagi - np.einsum("p,a,pb->ab", snap.mass, g, snap.x - o) / vol
            rows.append({"key": f"{name}/{where}", "case": name, "origin": where,
                         "ox": o[0], "oy": o[1], "oz": o[2],
                         "drescher_rai_pct": 100 * t.loc["drescher", "rai"],
                         "drescher_skew_pct": 100 * t.loc["drescher", "asymmetry"],
                         "desaxce2_rai_pct": 100 * t.loc["desaxce2", "rai"],
                         "bagi_rai_pct": 100 * t.loc["bagi", "rai"],
                         "identity_residual": float(np.abs(d - exact).max() / np.abs(bagi).max()),
                         "rest_residual": float(np.abs(d - rest).max() / np.abs(bagi).max())})
    return rows


ORIGIN_SCAN = ("table2-1536", "table3-1070")


def origin_scan_rows(points=31):
    """Drescher's RAI and ||skew||/||s|| with the origin moved along x across the floor (o_y
    at the particles' centre of mass), on beds at rest: the skew vanishes where o_x is the
    centre of mass too."""
    import numpy as np

    import stressgrid as sg

    rows = []
    for name in ORIGIN_SCAN:
        if not finished(name):
            continue
        snap = sg.read(OUT / name / "final.h5")
        hi = tomllib.loads((OUT / name / "case.toml").read_text())["container"]["hi"]
        com = snap.mass @ snap.x / snap.mass.sum()
        for ox in np.linspace(0.0, hi[0], points):
            t = sg.compare(snap, formulas=["drescher"], origin=(ox, com[1], 0.0))
            rows.append({"case": name, "ox": ox, "com_x": com[0],
                         "drescher_rai_pct": 100 * t.loc["drescher", "rai"],
                         "drescher_skew_pct": 100 * t.loc["drescher", "asymmetry"]})
    return rows



# the panels of the paper's Figs. 23, 27, 28 and 32: the mid-plane slice (y) of a grid with an
# odd number of cells along y, so the slice is the middle row of cells, through their centres
PANELS = {
    "fig23_bottom_gap": (("soft-1536", "sec9-lift"), "zz", (5, 5, 9)),
    "fig27_friction_szz": (("soft-1536", "sec9-no-wall-friction", "sec9-frictionless"), "zz",
                           (5, 5, 9)),
    "fig28_friction_syy": (("soft-1536", "sec9-no-wall-friction", "sec9-frictionless"), "yy",
                           (5, 5, 9)),
    "fig32_shape_szz": (tuple(f"sec9-shape-{k}" for k in SHAPES), "zz", (5, 5, 7)),
}


# Fig. 16: the paper's three grids of its 50k bed, here on the 7,200 bed, one colour scale
FIG16 = "fig16_szz_grids"


def slice_rows(names, component, shape):
    """Bagi's ``component`` on the middle y-row of cells of a ``shape`` grid over each bed's
    particles: one row per cell (case, grid shape, ix, iz, cell centre x and z, value,
    particles)."""
    import stressgrid as sg

    rows = []
    mid = shape[1] // 2
    for name in names:
        if not finished(name):
            return []
        snap = sg.read(OUT / name / "final.h5")
        lo, hi = snap.extent()
        f = sg.grid_stress(snap, "bagi", shape, bounds=(lo, hi))
        val = f.component(component)
        for ix in range(shape[0]):
            for iz in range(shape[2]):
                c = f.centers[ix, mid, iz]
                rows.append({"case": name, "shape": "x".join(map(str, shape)),
                             "ix": ix, "iz": iz, "x": c[0], "y": c[1],
                             "z": c[2], "value": val[ix, mid, iz],
                             "particles": int(f.count[ix, mid, iz])})
    return rows


# Fig. 26: the particles' displacement between two frames after the landing (which ends at
# about 0.1 s in these beds' energy logs): 0.1-0.2 s, the repacking, and the 0.1 s after it;
# the figure draws the first
FIG26 = ("soft-1536", "sec9-no-wall-friction", "sec9-frictionless")
FIG26_TIMES = ((0.1, 0.2), (0.2, 0.3))


def displacement_rows(names=FIG26, intervals=FIG26_TIMES):
    """Each particle's displacement between the frames nearest each interval's ends (s), for
    those whose centre lies within a diameter of the bed's mid-plane in y: case, interval, id,
    x, z and the displacement (m)."""
    import numpy as np

    import stressgrid as sg

    rows = []
    for name in names:
        if not (finished(name) and (OUT / name / "frames.h5").exists()):
            return []
        with sg.open(OUT / name / "frames.h5") as frames:
            ts = np.array([float(f.meta["time"]) for f in frames])
            for k, times in enumerate(intervals):
                a, b = (frames[int(np.argmin(np.abs(ts - t)))] for t in times)
                rows += _displacements(name, k, a, b)
    return rows


def _displacements(name, interval, a, b):
    import numpy as np

    ia, ib = np.argsort(a.ids), np.argsort(b.ids)
    if not np.array_equal(a.ids[ia], b.ids[ib]):
        raise RuntimeError(f"{name}: the frames at {a.meta['time']} and {b.meta['time']} s hold "
                           f"different particles")
    d = b.x[ib] - a.x[ia]
    lo, hi = b.extent()
    slab = np.abs(b.x[ib, 1] - 0.5 * (lo[1] + hi[1])) < 2.0 * b.semi.max()
    return [{"case": name, "interval": interval, "id": int(b.ids[ib[k]]),
             "t0": float(a.meta["time"]), "t1": float(b.meta["time"]), "x": b.x[ib[k], 0],
             "z": b.x[ib[k], 2], "dx": d[k, 0], "dy": d[k, 1], "dz": d[k, 2]}
            for k in np.flatnonzero(slab)]


def deposition_rows(name="table2-1536"):
    """Fig. 8's data: the bed's energies and the walls' forces through its deposition."""
    import pandas as pd

    if not finished(name):
        return []
    e = pd.read_csv(OUT / name / "energy.csv")
    w = pd.read_csv(OUT / name / "walls.csv")
    w["side_fz"] = w["fz"].where(w["wall"] != "z-", 0.0)
    w["floor_fz"] = w["fz"].where(w["wall"] == "z-", 0.0)
    walls = w.groupby("step")[["floor_fz", "side_fz"]].sum().reset_index()
    t = e.merge(walls, on="step", how="left")
    keep = ["time", "kinetic", "rotational", "elastic", "gravitational", "damping", "friction",
            "total", "rms_speed", "floor_fz", "side_fz"]
    return t[keep].to_dict("records")

def dynamic_rows(name, frames_every=1, origin=(0.0, 0.0, 0.0)):
    """Every formula through a dynamic case, frame by frame (exact accelerations from the run):
    time, rms speed, and for each formula s_zz, s_xz, s_zx, RAI and ||skew||/||s|| over the
    particles' extent; also the largest component difference |Nicot-2 - Bagi| over |Bagi|."""
    import numpy as np

    import stressgrid as sg

    rows = []
    path = OUT / name / "frames.h5"
    if not path.exists():
        return rows
    with sg.open(path) as frames:
        for k, snap in enumerate(frames):
            if k % frames_every:
                continue
            t = sg.compare(snap, origin=origin, kinematics="data")
            r = {"frame": k, "time": float(snap.meta["time"]),
                 "rms_speed": float(np.sqrt(np.mean(np.sum(snap.v ** 2, axis=1)))),
                 "contacts": int(snap.n_contacts)}
            for f in FORMULAS:
                r[f"{f}_szz"] = t.loc[f, "s_zz"]
                r[f"{f}_sxz"] = t.loc[f, "s_xz"]
                r[f"{f}_szx"] = t.loc[f, "s_zx"]
                r[f"{f}_rai_pct"] = 100 * t.loc[f, "rai"]
                r[f"{f}_skew_pct"] = 100 * t.loc[f, "asymmetry"]
            b = t.loc["bagi", [c for c in t.columns if c.startswith("s_")]].to_numpy(float)
            n2 = t.loc["nicot2", [c for c in t.columns if c.startswith("s_")]].to_numpy(float)
            r["nicot2_minus_bagi"] = float(np.abs(n2 - b).max() / max(np.abs(b).max(), 1e-300))
            rows.append(r)
    return rows


def provenance(names):
    """Each case's sha256 (of its case file), status and times, with the engine's version."""
    import hashlib
    import subprocess

    import refdem
    import stressgrid as sg

    commit = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                            capture_output=True, text=True).stdout.strip()
    out = {"engine": {"refdem": refdem.__version__, "stressgrid": sg.__version__,
                      "commit": commit}, "cases": {}}
    for name in names:
        if not finished(name):
            continue
        text = (OUT / name / "case.toml").read_text()
        sim_s, wall_s = run_times(name)
        info = info_of(name)
        out["cases"][name] = {"sha256": hashlib.sha256(text.encode()).hexdigest(),
                              "status": status(name),
                              "particles": tomllib.loads(text)["particles"]["count"],
                              "steps": int(info.get("steps", 0)), "simulated_s": sim_s,
                              "wall_s": round(wall_s, 1)}
    return out


def write_results():
    """examples/paper/results/*.csv and provenance.json from the finished runs in out/paper."""
    import json

    import pandas as pd

    RESULTS.mkdir(parents=True, exist_ok=True)
    used = set()

    def save(stem, rows, key="case"):
        if not rows:
            return
        pd.DataFrame(rows).to_csv(RESULTS / f"{stem}.csv", index=False, float_format="%.6g")
        if key in rows[0]:
            used.update(r[key] for r in rows)
        print(f"wrote {RESULTS / f'{stem}.csv'} ({len(rows)} rows)")

    real = realisation_rows()
    save("realisations", real)
    if real:
        save("seeds_summary", seeds_summary(real), key="-")
    rows = table4_rows()
    save("table4", rows, key="-")
    if rows:
        used.add("table2-1536")
    save("origin", origin_rows())
    save("origin_scan", origin_scan_rows())
    save("fig8_deposition", deposition_rows(), key="-")
    for stem, (names, comp, shape) in PANELS.items():
        save(stem, slice_rows(names, comp, shape))
    save(FIG16, [r for shape in SWEEP_FINE for r in slice_rows([TABLE6_CASE], "zz", shape)])
    if finished(TABLE6_CASE):
        save("table6_bed", [bed_measures(TABLE6_CASE)])
    save("fig26_displacement", displacement_rows())
    save("table6", table6_rows())
    save("table7", table7_rows())
    groups = {"stiffness": ["table2-1536", "soft-1536"],
              "sec9_lift_friction": ["soft-1536", "sec9-lift", "sec9-no-wall-friction",
                                     "sec9-frictionless"],
              "sec9_shape": [f"sec9-shape-{k}" for k in SHAPES]}
    for stem, names in groups.items():
        save(stem, [bed_measures(n) for n in names if finished(n)])
    if finished("sec8-collapse"):
        save("sec8_collapse", [bed_measures("sec8-collapse", shape=(5, 1, 6))])
    for name, stem in ((PLUVIATION, "pluviation_formulas"), ("sec8-collapse",
                                                             "collapse_formulas")):
        if finished(name):
            rows = dynamic_rows(name)
            save(stem, rows, key="-")
            if rows:
                used.add(name)
    if finished(PLUVIATION):
        t = pluviation()
        t.to_csv(RESULTS / "pluviation_profile.csv", index=False, float_format="%.6g")
        used.add(PLUVIATION)
    prov = provenance(sorted(used))
    (RESULTS / "provenance.json").write_text(json.dumps(prov, indent=1, sort_keys=True) + "\n")
    print(f"wrote {RESULTS / 'provenance.json'} ({len(prov['cases'])} cases)")


# ---------------------------------------------------------------------------- the document
TEMPLATE = ROOT / "examples" / "paper" / "reproduction.md.in"
DOC = ROOT / "docs" / "reproduction.md"


def _csv(results, stem):
    import pandas as pd

    return pd.read_csv(results / f"{stem}.csv")


def _fmt(v, spec):
    if isinstance(v, float) and math.isnan(v):
        return "–"
    if spec.endswith("c"):              # thousands separator for counts: ",c"
        return f"{int(v):,}"
    return format(v, spec)


def _md(header, rows):
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _rai_table(results, family, paper):
    t = _csv(results, "realisations")
    t = t[t["family"].isin([family, family + "-stiff"]) & (t["seed"] == 7)]
    t = t.sort_values(["family", "particles"])
    rows = []
    for _, r in t.iterrows():
        n = int(r["particles"])
        pw, pb = paper.get(n, (float("nan"), float("nan")))
        label = f"{n:,}" + (", E = 4.5e10" if r["family"].endswith("-stiff") else "")
        rows.append([label, f"{r['weber_rai_pct']:.2f} ({_fmt(pw, '.1f')})",
                     f"{r['weber_skew_pct']:.2f}", f"{r['bagi_rai_pct']:.1e} ({_fmt(pb, '.1e')})",
                     f"{r['bagi_skew_pct']:.1e}", f"{r['drescher_rai_pct']:.1f}",
                     f"{r['drescher_skew_pct']:.1f}", f"{r['bagi_szz']:.1f}", r["status"],
                     f"{r['simulated_s']:.3f} s", f"{r['wall_s']:.0f} s"])
    return _md(["particles", "Weber RAI % (paper)", "Weber skew %", "Bagi RAI % (paper)",
                "Bagi skew %", "Drescher RAI %", "Drescher skew %", "Bagi s_zz Pa", "state",
                "simulated", "run time"], rows)


def _seeds_table(results, family):
    t = _csv(results, "seeds_summary")
    t = t[t["family"] == family].sort_values("particles")

    def ms(r, c, spec):
        if math.isnan(r[c + "_mean"]):
            return "–"
        return f"{_fmt(r[c + '_mean'], spec)} ± {_fmt(r[c + '_std'], spec)}"

    rows = [[f"{int(r['particles']):,}", f"{int(r['realisations'])}",
             ms(r, "weber_rai_pct", ".1f"), ms(r, "weber_skew_pct", ".2f"),
             ms(r, "bagi_rai_pct", ".1e"), ms(r, "drescher_rai_pct", ".0f"),
             ms(r, "bagi_szz", ".0f")] + ([ms(r, "dome", ".2f")] if family == "table2" else [])
            for _, r in t.iterrows()]
    return _md(["particles", "beds", "Weber RAI %", "Weber skew %", "Bagi RAI %",
                "Drescher RAI %", "Bagi s_zz Pa"] + (["dome ratio"] if family == "table2"
                                                      else []), rows)


def _table4(results):
    t = _csv(results, "table4")
    rows = [[r["formula"], f"{r['s_xx']:.1f}", f"{r['s_yy']:.1f}", f"{r['s_zz']:.1f}",
             f"{r['s_xz']:.2f}", f"{r['s_zx']:.2f}", f"{r['rai_pct']:.3g} "
             f"({_fmt(r['paper_rai_pct'], '.3g')})", f"{r['skew_pct']:.2g}"]
            for _, r in t.iterrows()]
    return _md(["formula", "s_xx", "s_yy", "s_zz", "s_xz", "s_zx", "RAI % (paper)",
                "skew %"], rows)


def _origin_table(results):
    t = _csv(results, "origin")
    rows = [[r["case"], r["origin"], f"({1e3 * r['ox']:.1f}, {1e3 * r['oy']:.1f}, "
             f"{1e3 * r['oz']:.1f})", f"{r['drescher_rai_pct']:.2f}",
             f"{r['drescher_skew_pct']:.2f}", f"{r['desaxce2_rai_pct']:.1e}",
             f"{r['bagi_rai_pct']:.1e}", f"{r['identity_residual']:.0e}",
             f"{r['rest_residual']:.0e}"] for _, r in t.iterrows()]
    return _md(["case", "origin o", "o (mm)", "Drescher RAI %", "Drescher skew %",
                "De Saxcé-2 RAI %", "Bagi RAI %", "identity residual", "with a = 0"], rows)


def _measures_table(results, stem, label):
    t = _csv(results, stem)
    rows = [[label.get(r["case"], r["case"]), f"{int(r['particles']):,}", f"{r['s_zz']:.1f}",
             f"{r['s_yy']:.1f}", f"{r['k0']:.3f}", f"{r['dome']:.2f}",
             f"{100 * r['walls']:.1f} %", f"{r['bagi_rai_pct']:.1e}",
             f"{r['weber_rai_pct']:.2f}", r["status"], f"{r['simulated_s']:.3f} s",
             f"{r['wall_s']:.0f} s"] for _, r in t.iterrows()]
    return _md(["case", "particles", "s_zz Pa", "s_yy Pa", "K0", "dome ratio",
                "weight on side walls", "Bagi RAI %", "Weber RAI %", "state", "simulated",
                "run time"], rows)


def _dynamic_table(results, stem, times):
    import numpy as np

    t = _csv(results, stem)
    rows = []
    for want in times:
        r = t.iloc[int(np.argmin(np.abs(t["time"].to_numpy() - want)))]
        rows.append([f"{r['time']:.2f}", f"{r['rms_speed']:.2g}"] +
                    [f"{r[f + '_szz']:.0f} / {r[f + '_skew_pct']:.2g}" for f in FORMULAS])
    return _md(["t s", "rms speed m/s"] + [f"{f} s_zz Pa / skew %" for f in FORMULAS], rows)


def _pluviation_table(results):
    t = _csv(results, "pluviation_profile")
    pick = t.iloc[:: max(len(t) // 10, 1)]
    rows = [[f"{r['time']:.2f}", f"{1e3 * r['z_max_compression']:.1f}",
             f"{1e3 * r['top_packed']:.1f}", f"{max(r['max_compression'], 0.0):.0f}"]
            for _, r in pick.iterrows()]
    return _md(["t s", "z of the largest compression mm", "top of the packed layer mm",
                "largest compression Pa"], rows)


def _stiff_table(results):
    """The time a rerun at the paper's stiffness would take: the explicit step scales as
    E^(-1/2) (the contact's period), so the steps and the wall time grow by sqrt(4.5e10 / E)."""
    import json

    prov = json.loads((results / "provenance.json").read_text())
    rows = []
    total = 0.0
    for name, c in sorted(prov["cases"].items()):
        text = cases().get(name)
        if text is None:
            continue
        E = tomllib.loads(text)["material"]["youngs_modulus"]
        if E >= PAPER_E:
            continue
        est = c["wall_s"] * math.sqrt(PAPER_E / E)
        total += est
        if _family(name) is None or _family(name)[2] == 7:      # the other seeds: in the total
            rows.append([name, f"{E:.0e}", f"{c['wall_s']:.0f} s", f"{est / 3600:.1f} h"])
    rows.append(["all of them, the other realisations included", "", "", f"{total / 3600:.0f} h"])
    return _md(["case", "E (Pa)", "run time here", "at E = 4.5e10 (estimate)"], rows)


def _runs_table(results):
    import json

    prov = json.loads((results / "provenance.json").read_text())
    rows = [[name, f"{c['particles']:,}", c["status"], f"{c['simulated_s']:.3f} s",
             f"{c['wall_s']:.0f} s", f"`{c['sha256'][:12]}`"]
            for name, c in sorted(prov["cases"].items())]
    return _md(["case", "particles", "state", "simulated", "run time", "case sha256"], rows)


def _table6(results):
    t = _csv(results, "table6")
    rows = []
    for col in ("central", "edge"):
        c = t[t["column"] == col].sort_values("iz", ascending=False)
        for (_, r), paper in zip(c.iterrows(), PAPER_TABLE6[col]):
            rows.append([r["level"], col, f"{int(r['particles'])}"] +
                        [f"{r[f's_{a}{a}']:.0f} ({p:.0f})" for a, p in zip("xyz", paper)] +
                        [f"{r['s_xy']:.1f}", f"{r['s_xz']:.1f}", f"{r['s_yz']:.1f}",
                         f"{r['rai_pct']:.1e}", f"{r['skew_pct']:.1e}", f"{r['post_diff']:.0e}"])
    return _md(["grid", "column", "particles", "s_xx Pa (paper)", "s_yy Pa (paper)",
                "s_zz Pa (paper)", "s_xy", "s_xz", "s_yz", "RAI %", "skew %",
                "in-run vs afterwards"], rows)


def _table7(results):
    t = _csv(results, "table7")
    rows = []
    for _, r in t.iterrows():
        paper = PAPER_TABLE7.get(r["shape"], (float("nan"),) * 3)
        rows.append([r["shape"], f"{1e3 * r['cell_dx']:.1f} × {1e3 * r['cell_dy']:.1f} × "
                     f"{1e3 * r['cell_dz']:.1f}", f"{int(r['count'])}"] +
                    [f"{r[f's_{a}{a}']:.0f} ({_fmt(float(p), '.0f')})"
                     for a, p in zip("xyz", paper)] +
                    [f"{r['s_xz']:.1f}", f"{r['s_yz']:.1f}", f"{100 * r['rai']:.1e}",
                     f"{r['skew_pct']:.1e}", f"{r['whole_region_check']:.0e}"])
    return _md(["grid", "cell mm", "particles in the cell", "s_xx Pa (paper)",
                "s_yy Pa (paper)", "s_zz Pa (paper)", "s_xz", "s_yz", "RAI %", "skew %",
                "cells' mean vs whole bed"], rows)


SHAPE_LABELS = {"sec9-shape-sphere": "sphere 1:1:1", "sec9-shape-e1": "ellipsoid-1 1:0.8:0.6",
                "sec9-shape-e2": "ellipsoid-2 1:0.8:0.4", "sec9-shape-e3": "ellipsoid-3 1:0.6:0.4"}
STIFF_LABELS = {"table2-1536": "E = 4.5e10", "soft-1536": "E = 1e7"}
SEC9_LABELS = {"soft-1536": "base", "sec9-lift": "lift 5 cm",
               "sec9-no-wall-friction": "no wall friction", "sec9-frictionless": "no friction"}


def _tables(results):
    return {
        "table2": lambda: _rai_table(results, "table2", PAPER_TABLE2),
        "table3": lambda: _rai_table(results, "table3", PAPER_TABLE3),
        "seeds2": lambda: _seeds_table(results, "table2"),
        "seeds3": lambda: _seeds_table(results, "table3"),
        "table4": lambda: _table4(results),
        "origin": lambda: _origin_table(results),
        "stiffness": lambda: _measures_table(results, "stiffness", STIFF_LABELS),
        "sec9": lambda: _measures_table(results, "sec9_lift_friction", SEC9_LABELS),
        "shape": lambda: _measures_table(results, "sec9_shape", SHAPE_LABELS),
        "collapse": lambda: _measures_table(results, "sec8_collapse", {}),
        "table6_bed": lambda: _measures_table(results, "table6_bed", {}),
        "pluviation": lambda: _pluviation_table(results),
        "pluviation_formulas": lambda: _dynamic_table(
            results, "pluviation_formulas", (0.1, 0.2, 0.3, 0.4, 0.6)),
        "collapse_formulas": lambda: _dynamic_table(
            results, "collapse_formulas", (0.04, 0.1, 0.2, 0.4, 0.8)),
        "table6": lambda: _table6(results),
        "table7": lambda: _table7(results),
        "runs": lambda: _runs_table(results),
        "stiff_estimates": lambda: _stiff_table(results),
    }



def _trend(summary, col):
    """Whether the mean of ``col`` falls with size beyond the scatter: the smallest size's mean
    minus the largest's, against their standard deviations added."""
    t = summary[summary["realisations"] >= 3].sort_values("particles")
    a, b = t.iloc[0], t.iloc[-1]
    gap = a[col + "_mean"] - b[col + "_mean"]
    spread = a[col + "_std"] + b[col + "_std"]
    means = t[col + "_mean"].to_numpy()
    monotone = bool((means[1:] <= means[:-1]).all())
    word = ("falls with size beyond the scatter" if gap > spread else
            "does not fall with size beyond the scatter")
    return (f"{word} ({int(a['particles']):,}: {a[col + '_mean']:.3g} ± {a[col + '_std']:.2g}; "
            f"{int(b['particles']):,}: {b[col + '_mean']:.3g} ± {b[col + '_std']:.2g}; the means "
            f"{'fall' if monotone else 'do not fall'} monotonically)")


def _claims(results):
    """Verdicts the document prints, each computed from the results (so the text cannot claim
    what the numbers do not show)."""
    import numpy as np

    def real():
        return _csv(results, "realisations")

    def summary(fam):
        t = _csv(results, "seeds_summary")
        return t[t["family"] == fam]

    def bound(fam, col, limit, what, upper):
        """Whether every bed of ``fam`` has ``col`` below (``upper``) or above ``limit``."""
        t = real()
        t = t[t["family"] == fam]
        edge = t[col].max() if upper else t[col].min()
        ok = edge < limit if upper else edge > limit
        return (f"{'holds' if ok else 'does not hold'}: {what} is at "
                f"{'most' if upper else 'least'} {edge:.2g} % over all {len(t)} beds "
                f"(limit {limit:g} %)")

    def dyn(stem):
        return _csv(results, stem)

    def nicot2_symmetric(stem):
        t = dyn(stem)
        worst = t["nicot2_skew_pct"].max()
        return (f"{'holds' if worst < 1e-6 else 'does not hold'}: its ||skew||/||s|| is at most "
                f"{worst:.1e} % over {len(t)} frames")

    def nicot2_to_bagi(stem):
        t = dyn(stem)
        last = t.iloc[-1]
        return (f"{'holds' if last['nicot2_minus_bagi'] < 1e-3 else 'does not hold'}: in the "
                f"last frame (t = {last['time']:.2f} s, rms speed {last['rms_speed']:.1g} m/s) "
                f"Nicot-2 differs from Bagi by {last['nicot2_minus_bagi']:.1e} of Bagi's "
                f"largest component")

    def moving_skew(stem, formula):
        t = dyn(stem)
        moving = t[t["rms_speed"] > 0.05]
        k = moving[f"{formula}_skew_pct"].idxmax()
        return (f"{moving[f'{formula}_skew_pct'].max():.3g} % at t = {t.loc[k, 'time']:.2f} s")

    def pluviation_peak():
        t = _csv(results, "pluviation_profile")
        raining = t[(t["rms_speed"] > 0.05) & (t["max_compression"] > 0)]
        near = (np.abs(raining["z_max_compression"] - raining["top_packed"]) < 0.01).mean()
        floor = (raining["z_max_compression"] < 0.01).mean()
        return (f"of the {len(raining)} frames during the rain (rms speed above 0.05 m/s) the "
                f"largest compression is within 10 mm of the top of the packed layer in "
                f"{100 * near:.0f} % and within 10 mm of the floor in {100 * floor:.0f} %")

    def stiffness_scatter():
        t = _csv(results, "stiffness").set_index("case")
        sd = _csv(results, "seeds_summary").set_index("key").loc["table2-1536"]
        out = []
        for col, what, spec in (("s_zz", "s_zz", ".1f"), ("dome", "dome ratio", ".2f")):
            d = abs(t.loc["table2-1536", col] - t.loc["soft-1536", col])
            std = sd[f"{'bagi_szz' if col == 's_zz' else col}_std"]
            word = "less" if d < std else "more"
            out.append(f"the {what} differs by {d:{spec}}, {word} than the standard deviation "
                       f"of the stiff bed's five realisations ({std:{spec}})")
        return "; ".join(out)

    def collapse_dome():
        c = _csv(results, "sec8_collapse").iloc[0]
        sd = _csv(results, "seeds_summary").set_index("key").loc["table2-1536"]
        lo = sd["dome_mean"] - sd["dome_std"]
        return (f"{'holds' if c['dome'] < lo else 'not shown beyond the scatter'}: the "
                f"collapse's dome ratio is "
                f"{c['dome']:.2f} against {sd['dome_mean']:.2f} ± {sd['dome_std']:.2f} for the "
                f"narrow 1,536 beds (five realisations), and its end walls carry "
                f"{100 * c['walls']:.1f} % of the weight")

    def energy_total():
        t = _csv(results, "fig8_deposition")
        released = t["gravitational"].iloc[0] - t["gravitational"].min()
        drift = t["total"].max() - t["total"].min()
        return (f"the total varies by {100 * drift / released:.2g} % of the gravitational "
                f"energy released ({released:.3g} J)")

    def fig26_motion():
        t = _csv(results, "fig26_displacement")
        t["d"] = 1e3 * np.sqrt(t["dx"] ** 2 + t["dy"] ** 2 + t["dz"] ** 2)
        out, walls, none = [], [], []
        for _, g in t.groupby("interval"):
            mean = g.groupby("case")["d"].mean()
            base, nwf, nf = (mean[c] for c in FIG26)
            walls.append(nwf > base)
            none.append(nf > base)
            out.append(f"from {g['t0'].iloc[0]:.2f} to {g['t1'].iloc[0]:.2f} s the mean "
                       f"displacement is {base:.3f} mm with friction, {nwf:.3f} mm without wall "
                       f"friction and {nf:.3f} mm without any")

        def verdict(ok):
            return "holds" if all(ok) else "does not hold" if not any(ok) else \
                "holds in one interval of two"
        return (f"for the bed without wall friction it {verdict(walls)}, for the bed without "
                f"any friction (no boundary friction either) it {verdict(none)}: "
                + "; ".join(out))

    def table6_depth():
        t = _csv(results, "table6")
        # bottom (iz = 0) to top: less compressive at each level up
        cols = [c.sort_values("iz")["s_zz"].to_numpy() for _, c in t.groupby(["ix", "iy"])]
        grows = sum(bool(np.all(np.diff(c) > 0)) for c in cols)
        word = "holds" if grows == len(cols) else "does not hold"
        return (f"{word}: s_zz is more compressive at each level down in {grows} of the "
                f"{len(cols)} columns")

    def dome_7200():
        d = float(_csv(results, "table6_bed")["dome"].iloc[0])
        return (f"{'holds' if d > 1.0 else 'does not hold'} on our bed: its dome ratio (as in "
                f"Table 2, on a 3 x 3 x 6 grid) is {d:.2f}")

    def table6_step():
        import json

        step = int(_csv(results, "table6")["step"].max())
        case = json.loads((results / "provenance.json").read_text())["cases"][TABLE6_CASE]
        last = int(case["steps"])
        if step == last:
            return f"step {step:,}, the final state"
        return (f"step {step:,}, the run's last frame (its rest check came {last - step:,} steps "
                f"later, at step {last:,})")

    def below(stem, col, limit):
        """The largest ``col`` of a results file, and whether it is below ``limit``."""
        worst = float(_csv(results, stem)[col].max())
        return worst, "holds" if worst < limit else "does not hold"

    def table6_symmetric():
        worst, word = below("table6", "rai_pct", 1e-2)
        return (f"{word}: the largest RAI of the 36 cells is {worst:.1e} % (skew "
                f"{below('table6', 'skew_pct', 1e-2)[0]:.1e} %; the paper's largest in Table 6 "
                f"is 2.7e-02 %)")

    def table6_inrun():
        worst, word = below("table6", "post_diff", 1e-9)
        return (f"{word}: the largest difference of a component, relative to its cell's "
                f"largest, is {worst:.0e}")

    def table7_denser():
        t = _csv(results, "table7").set_index("shape")
        seq = [t.loc["x".join(map(str, s))] for s in SWEEP_7K]
        out = []
        for a in "xyz":
            m = [-r[f"s_{a}{a}"] for r in seq]
            up = bool(np.all(np.diff(m) > 0))
            out.append(f"s_{a}{a} {'grows' if up else 'does not grow'} "
                       f"({', '.join(f'{-v:.0f}' for v in m)} Pa)")
        ok = all("does not" not in o for o in out)
        return (f"{'holds' if ok else 'does not hold'} on our bed: from 1x1x1 to 3x3x3 to "
                f"5x5x5 " + "; ".join(out))

    def desaxce2_origin():
        t = _csv(results, "origin")
        d, b = t["desaxce2_rai_pct"], t["bagi_rai_pct"]
        return (f"Over these beds and origins its RAI is {d.min():.2g} to {d.max():.2g} %, "
                f"against Bagi's {b.min():.2g} to {b.max():.2g} %")

    return {
        "bagi2": lambda: bound("table2", "bagi_rai_pct", 0.03, "Bagi's RAI", True),
        "weber2": lambda: bound("table2", "weber_rai_pct", 1.0, "Weber's RAI", False),
        "bagi3": lambda: bound("table3", "bagi_rai_pct", 0.3, "Bagi's RAI", True),
        "weber3": lambda: bound("table3", "weber_rai_pct", 1.0, "Weber's RAI", False),
        "trend_weber2": lambda: _trend(summary("table2"), "weber_rai_pct"),
        "trend_weber_skew2": lambda: _trend(summary("table2"), "weber_skew_pct"),
        "trend_weber3": lambda: _trend(summary("table3"), "weber_rai_pct"),
        "trend_bagi2": lambda: _trend(summary("table2"), "bagi_rai_pct"),
        "nicot2_sym_pluviation": lambda: nicot2_symmetric("pluviation_formulas"),
        "nicot2_sym_collapse": lambda: nicot2_symmetric("collapse_formulas"),
        "nicot2_bagi_pluviation": lambda: nicot2_to_bagi("pluviation_formulas"),
        "nicot2_bagi_collapse": lambda: nicot2_to_bagi("collapse_formulas"),
        **{f"skew_{f}_{stem[:4]}": (lambda f=f, stem=stem: moving_skew(stem, f))
           for f in FORMULAS for stem in ("pluviation_formulas", "collapse_formulas")},
        "pluviation_peak": pluviation_peak,
        "desaxce2_origin": desaxce2_origin,
        "stiffness_scatter": stiffness_scatter,
        "collapse_dome": collapse_dome,
        "energy_total": energy_total,
        "fig26_motion": fig26_motion,
        "table6_depth": table6_depth,
        "table6_symmetric": table6_symmetric,
        "table6_step": table6_step,
        "dome_7200": dome_7200,
        "table6_inrun": table6_inrun,
        "table7_denser": table7_denser,
    }

def _value(results, stem, key, col, spec, cache):
    """One number of a results file: the row whose first column is ``key``."""
    import json

    if stem == "provenance":
        prov = cache.setdefault("provenance", json.loads(
            (results / "provenance.json").read_text()))
        return _fmt(prov["cases"][key][col], spec)
    t = cache.setdefault(stem, _csv(results, stem))
    first = t.columns[0]
    hit = t[t[first].astype(str) == key]
    if len(hit) != 1:
        raise KeyError(f"{stem}.csv: {len(hit)} rows with {first} = {key}")
    return _fmt(hit.iloc[0][col], spec)


def render_doc(results=RESULTS, template=TEMPLATE):
    """docs/reproduction.md from its template and the committed results: ``{{table NAME}}`` is
    a table, ``{{claim NAME}}`` a verdict computed from the results, ``{{FILE KEY COLUMN
    FORMAT}}`` one number (the row of FILE.csv whose first column is KEY; FILE ``provenance``
    reads provenance.json)."""
    import re

    tables = _tables(results)
    claims = _claims(results)
    cache = {}

    def sub(m):
        parts = m.group(1).split()
        if parts[0] == "table":
            return tables[parts[1]]()
        if parts[0] == "claim":
            return claims[parts[1]]()
        stem, key, col, spec = parts
        return _value(results, stem, key, col, spec, cache)

    return re.sub(r"\{\{\s*(.+?)\s*\}\}", sub, template.read_text())

FIGURES = ROOT / "docs" / "figures"


def figures():
    """Figs. 10, 12-18 and the shape/collapse slices, through stressgrid's CLI and matplotlib,
    into docs/figures."""
    import subprocess

    import os

    sgcli = str(Path(sys.executable).with_name("stressgrid"))
    FIGURES.mkdir(parents=True, exist_ok=True)
    # pyvista (the isosurface) renders off-screen through EGL
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

    def plot(name, png, args):
        if not finished(name):
            print(f"{name} has not run; {png} skipped")
            return
        subprocess.run([sgcli, "plot", str(OUT / name / "final.h5"), "--component", "zz", *args,
                        "-o", str(FIGURES / png), "--force"], check=True)
        print(f"wrote docs/figures/{png}")

    jobs = [("table6-7200", "fig10_szz_3x3x4_y.png", ["--shape", "3x3x4", "--slice", "y"]),
            ("table6-7200", "fig12_szz_9x9x12_y_contour.png",
             ["--shape", "9x9x12", "--slice", "y"]),
            ("table6-7200", "fig13_szz_9x9x12_y_zebra.png",
             ["--shape", "9x9x12", "--slice", "y", "--style", "zebra"]),
            ("table6-7200", "fig14_szz_9x9x12_z.png", ["--shape", "9x9x12", "--slice", "z"]),
            ("table6-7200", "fig15_szz_9x9x12_isosurface.png",
             ["--shape", "9x9x12", "--isosurface", "-600"]),
            ("table6-7200", "fig15b_szz_9x9x12_isosurfaces.png",
             ["--shape", "9x9x12", "--isosurface=-300,-600,-900"])]
    jobs += [("sec8-collapse", "fig22_collapse_szz_y_zebra.png",
              ["--shape", "20x1x8", "--slice", "y", "--style", "zebra"])]
    for name, png, args in jobs:
        plot(name, png, args)
    t = pluviation()
    if t is not None and len(t):
        pluviation_figures(t)
    collapse_figure()
    results_figures()
    assembly_figures()


PANEL_LABELS = {"soft-1536": "1,536 spheres, E = 1e7", "sec9-lift": "lifted 5 cm",
                "sec9-no-wall-friction": "no wall friction", "sec9-frictionless": "no friction",
                **SHAPE_LABELS}


def panel_figure(t, names, component, shape, stem):
    """Bagi's component on the mid-plane of each case, side by side, one colour scale for all
    panels (the panels are meant to be compared), one colour bar."""
    grid = " x ".join(map(str, shape))
    panels = [(PANEL_LABELS.get(name, name), t[t["case"] == name], shape) for name in names]
    draw_panels(t, panels, f"Bagi s_{component} (Pa); {grid} cells, the middle row in y", stem)


def draw_panels(t, panels, label, stem):
    """Panels (title, rows of ``slice_rows``, grid shape) side by side, one colour scale (of all
    of ``t``) and one colour bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    vmin, vmax = float(t["value"].min()), float(max(t["value"].max(), 0.0))
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels) + 1.0, 4.2), dpi=100,
                             layout="constrained", squeeze=False)
    for ax, (title, g, shape) in zip(axes[0], panels):
        img = np.full((shape[0], shape[2]), np.nan)
        img[g["ix"].to_numpy(), g["iz"].to_numpy()] = g["value"].to_numpy()
        dx = np.diff(np.sort(g["x"].unique()))[0]
        dz = np.diff(np.sort(g["z"].unique()))[0]
        ext = (1e3 * (g["x"].min() - dx / 2), 1e3 * (g["x"].max() + dx / 2),
               1e3 * (g["z"].min() - dz / 2), 1e3 * (g["z"].max() + dz / 2))
        im = ax.imshow(img.T, origin="lower", extent=ext, cmap="viridis_r", vmin=vmin,
                       vmax=vmax, aspect="equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85, label=label)
    fig.savefig(FIGURES / f"{stem}.png")
    plt.close(fig)
    print(f"wrote docs/figures/{stem}.png")


def results_figures(results=RESULTS):
    """The figures drawn from the committed results alone: every formula through the
    pluviation and the collapse, and Drescher's asymmetry against its origin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    styles = {"weber": ("C0", "-"), "drescher": ("C1", "-"), "bagi": ("k", "-"),
              "desaxce": ("C2", "--"), "nicot": ("C3", "-"), "nicot2": ("C4", ":"),
              "desaxce2": ("C5", "--")}
    for stem, png, title in (
            ("pluviation_formulas", "dyn_pluviation_formulas.png",
             "3,000 spheres raining into a 3 x 3 cm box"),
            ("collapse_formulas", "dyn_collapse_formulas.png",
             "3,072 spheres: a column collapsing into a 12 cm box")):
        if not (results / f"{stem}.csv").exists():
            continue
        t = pd.read_csv(results / f"{stem}.csv")
        fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6.5), dpi=100, sharex=True,
                                   layout="constrained")
        for f, (c, ls) in styles.items():
            a.plot(t["time"], t[f"{f}_szz"], color=c, ls=ls, label=f)
            b.semilogy(t["time"], t[f"{f}_skew_pct"].clip(lower=1e-14), color=c, ls=ls,
                       label=f)
        a.set_ylabel("whole-bed s_zz (Pa)")
        a.set_title(f"{title}: every formula, frame by frame", fontsize=10)
        a.legend(ncol=4, fontsize=8)
        b.set_ylabel("||skew|| / ||s|| (%)")
        b.set_xlabel("t (s)")
        fig.savefig(FIGURES / png)
        plt.close(fig)
        print(f"wrote docs/figures/{png}")
    if (results / "fig8_deposition.csv").exists():
        t = pd.read_csv(results / "fig8_deposition.csv")
        fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6), dpi=100, sharex=True,
                                   layout="constrained")
        a.plot(t["time"], t["floor_fz"], "k-", label="floor")
        a.plot(t["time"], t["side_fz"], "C0-", label="side walls (their sum)")
        a.set_ylabel("vertical wall force (N)")
        a.legend(fontsize=8)
        a.set_title("The 1,536 bed (E = 4.5e10 Pa) during its deposition (the paper's Fig. 8)",
                    fontsize=10)
        for c, col in zip(("C1", "C2", "C3", "C4", "C5", "k"),
                          ("kinetic", "rotational", "elastic", "damping", "friction", "total")):
            b.plot(t["time"], t[col], color=c, label=col)
        b.plot(t["time"], t["gravitational"] - t["gravitational"].iloc[0], "C6-",
               label="gravitational (change)")
        b.set_ylabel("energy (J)")
        b.set_xlabel("t (s)")
        b.legend(fontsize=8, ncol=2)
        fig.savefig(FIGURES / "fig08_deposition_forces_energy.png")
        plt.close(fig)
        print("wrote docs/figures/fig08_deposition_forces_energy.png")
    for stem, (names, comp, shape) in PANELS.items():
        if (results / f"{stem}.csv").exists():
            panel_figure(pd.read_csv(results / f"{stem}.csv"), names, comp, shape, stem)
    if (results / f"{FIG16}.csv").exists():
        t = pd.read_csv(results / f"{FIG16}.csv")
        panels = [(f"{grid} cells ({int(g['particles'].mean())} spheres a cell)", g,
                   tuple(int(n) for n in grid.split("x")))
                  for grid, g in t.groupby("shape", sort=False)]
        draw_panels(t, panels, "Bagi s_zz (Pa) of the 7,200 bed, the middle row of cells in y",
                    FIG16)
    if (results / "fig26_displacement.csv").exists():
        displacement_figure(pd.read_csv(results / "fig26_displacement.csv"))
    if (results / "origin_scan.csv").exists():
        t = pd.read_csv(results / "origin_scan.csv")
        fig, ax = plt.subplots(figsize=(6.5, 4), dpi=100, layout="constrained")
        for k, (name, g) in enumerate(t.groupby("case", sort=False)):
            ax.plot(1e3 * g["ox"], g["drescher_skew_pct"], f"C{k}-", label=name)
            ax.axvline(1e3 * g["com_x"].iloc[0], color=f"C{k}", ls=":", lw=1)
        ax.set_xlabel("origin o_x (mm); dotted: the bed's centre of mass")
        ax.set_ylabel("Drescher ||skew|| / ||s|| (%)")
        ax.set_title("Drescher's asymmetry at rest is the moment of the weight about o",
                     fontsize=10)
        ax.legend(fontsize=8)
        fig.savefig(FIGURES / "drescher_origin.png")
        plt.close(fig)
        print("wrote docs/figures/drescher_origin.png")


def pluviation_figures(t):
    """Fig. 17 (sigma_zz on the mid-plane at four stages) and Fig. 18 (the height of the largest
    compression against the top of the packed layer, over time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    ax.plot(t["time"], 1e3 * t["top_packed"], "k-", label="top of the packed layer")
    loaded = t["max_compression"] > 0
    ax.plot(t["time"][loaded], 1e3 * t["z_max_compression"][loaded], "r.",
            label="height of the largest compression (horizontal mean)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("height (mm)")
    ax.set_title("3,000 spheres raining into a 3 x 3 cm box: where sigma_zz peaks")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(FIGURES / "fig18_pluviation_max_vs_top.png")
    plt.close(fig)
    print("wrote docs/figures/fig18_pluviation_max_vs_top.png")

    name = PLUVIATION
    case = tomllib.loads((OUT / name / "case.toml").read_text())
    lo, hi = case["container"]["lo"], case["container"]["hi"][:2] + [PLUV_TOP]
    n = len(t)
    # the frames where the packed layer first reaches 25, 50 and 75 % of its final height, and
    # the last one (at rest)
    final = float(t["top_packed"].iloc[-1])
    picks = [int(np.argmax(t["top_packed"].to_numpy() >= q * final)) for q in (0.25, 0.5, 0.75)]
    wanted = sorted({int(t["frame"].iloc[k]) for k in picks + [n - 1]})
    stage_figure(name, wanted, lo, hi, (6, 1, 30), "fig17_pluviation_stages.png", vertical=False)


def displacement_figure(t):
    """Fig. 26: the displacement vectors (x, z) of the mid-plane particles of each case, one
    arrow scale and one colour scale (the displacement's length) for all panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = t[t["interval"] == 0]
    names = list(dict.fromkeys(t["case"]))
    mag = 1e3 * np.sqrt(t["dx"] ** 2 + t["dy"] ** 2 + t["dz"] ** 2)
    top = float(np.percentile(mag, 99))
    fig, axes = plt.subplots(1, len(names), figsize=(3.3 * len(names) + 1.0, 4.6), dpi=100,
                             layout="constrained", squeeze=False)
    for ax, name in zip(axes[0], names):
        g = t[t["case"] == name]
        m = mag[g.index]
        q = ax.quiver(1e3 * g["x"], 1e3 * g["z"], 1e3 * g["dx"], 1e3 * g["dz"], m,
                      cmap="plasma", clim=(0.0, top), angles="xy", scale_units="xy",
                      scale=top / 3.0, width=0.006)
        ax.set_aspect("equal")
        ax.set_title(f"{SEC9_LABELS.get(name, name)}", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
    t0, t1 = float(t["t0"].iloc[0]), float(t["t1"].iloc[0])
    fig.suptitle(f"Displacement of the particles within a diameter of the mid-plane, from "
                 f"t = {t0:.2f} to {t1:.2f} s (an arrow of 3 mm is {top:.2g} mm)", fontsize=9)
    fig.colorbar(q, ax=axes[0].tolist(), shrink=0.85, extend="max",
                 label="displacement (mm)")
    fig.savefig(FIGURES / "fig26_displacement.png")
    plt.close(fig)
    print("wrote docs/figures/fig26_displacement.png")


def particle_mesh(snap, keep=None, resolution=10):
    """The particles as one surface: a unit sphere scaled by each particle's semi-axes and turned
    by its rotation (spheres: equal axes), then moved to its centre; ``keep`` selects some."""
    import numpy as np
    import pyvista as pv

    unit = pv.Sphere(radius=1.0, theta_resolution=resolution, phi_resolution=resolution)
    idx = np.arange(snap.n_particles) if keep is None else np.flatnonzero(keep)
    body = unit.points[None, :, :] * snap.semi[idx][:, None, :]
    if snap.rot is not None:
        body = np.einsum("nij,npj->npi", snap.rot[idx], body)
    pts = (body + snap.x[idx][:, None, :]).reshape(-1, 3)
    faces = unit.faces.reshape(-1, 4)
    m = unit.n_points
    shifted = np.concatenate([faces[:, :1].repeat(len(idx), 0).reshape(len(idx), -1, 1),
                              faces[None, :, 1:] + m * np.arange(len(idx))[:, None, None]],
                             axis=2)
    return pv.PolyData(pts, shifted.reshape(-1))


# Figs. 7, 9, 11, 20 and 31: the assemblies at rest (the paper's pictures of its beds)
ASSEMBLIES = {
    "fig07_sphere_beds": [f"table2-{n}" for n in TABLE2],
    "fig09_ellipsoid_beds": [f"table3-{n}" for n in TABLE3],
    "fig11_bed_7200": [TABLE6_CASE],
    "fig20_cross_section": ["sec9-shape-sphere", "sec9-shape-e1"],
    "fig31_shape_beds": [f"sec9-shape-{k}" for k in SHAPES],
}


def assembly_figures():
    """Renders of the beds at rest, one panel each (each at its own scale: the label gives the
    bed's size), in one colour (no colour to read); Fig. 20 is the slab of particles whose centres lie within a largest radius of the
    mid-plane in y, seen face on."""
    import os

    import numpy as np

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    import stressgrid as sg

    for png, names in ASSEMBLIES.items():
        names = [n for n in names if finished(n)]
        if not names:
            continue
        side = 420 if len(names) < 3 else 300
        plotter = pv.Plotter(off_screen=True, shape=(1, len(names)),
                             window_size=(side * len(names), 520), border=False)
        for k, name in enumerate(names):
            snap = sg.read(OUT / name / "final.h5")
            keep = None
            if png == "fig20_cross_section":
                lo, hi = snap.extent()
                keep = np.abs(snap.x[:, 1] - 0.5 * (lo[1] + hi[1])) < snap.semi.max()
            plotter.subplot(0, k)
            plotter.add_mesh(particle_mesh(snap, keep), color="tan", smooth_shading=True)
            lo, hi = snap.extent()
            size = " x ".join(f"{1e3 * d:.0f}" for d in hi - lo)
            label = SHAPE_LABELS.get(name, f"{snap.n_particles:,} particles")
            plotter.add_text(f"{label}\n{size} mm", font_size=9)
            plotter.view_xz() if png == "fig20_cross_section" else plotter.view_isometric()
        plotter.screenshot(str(FIGURES / f"{png}.png"))
        plotter.close()
        print(f"wrote docs/figures/{png}.png")


def stage_figure(name, wanted, lo, hi, shape, png, vertical):
    """sigma_zz on the mid-plane (y) of the case's frames ``wanted``, each beside the particles of
    the mid-plane slab coloured by speed: in a row (``vertical`` False) or stacked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    import stressgrid as sg

    fields = {}
    with sg.open(OUT / name / "frames.h5") as frames:
        for k, snap in enumerate(frames):
            if k in wanted:
                f = sg.grid_stress(snap, "bagi", shape, bounds=(lo, hi))
                fields[k] = (float(snap.meta["time"]), f.component("zz")[:, 0, :], snap)
            if k >= max(wanted):
                break
    wanted = [k for k in wanted if k in fields]
    # one colour scale for every stage, set by the last (static) one so that its structure
    # shows; stages that compress more saturate (the colour bar's arrow)
    vmin = 1.25 * float(fields[wanted[-1]][1].min())
    transient = min(float(v[1].min()) for v in fields.values()) < vmin
    m = len(wanted)
    if vertical:
        fig, axes = plt.subplots(m, 2, figsize=(9, 1.0 + 1.6 * m), dpi=100, layout="constrained")
    else:
        fig, axes = plt.subplots(1, 2 * m, figsize=(3.2 * m + 1.2, 4.5), dpi=100,
                                 layout="constrained")
    axes = np.asarray(axes).reshape(-1, 2)          # one (sigma_zz, particles) pair per stage
    extent = (1e3 * lo[0], 1e3 * hi[0], 1e3 * lo[2], 1e3 * hi[2])
    for row, k in enumerate(wanted):
        time_k, szz, snap = fields[k]
        a, b = axes[row]
        im = a.imshow(szz.T, origin="lower", extent=extent, aspect="auto", cmap="viridis_r",
                      vmin=vmin, vmax=0)
        a.set_title(f"sigma_zz, t = {time_k:.2f} s", fontsize=8)
        mid = np.abs(snap.x[:, 1] - 0.5 * (lo[1] + hi[1])) < 0.006
        sc = b.scatter(1e3 * snap.x[mid, 0], 1e3 * snap.x[mid, 2], s=1.5,
                       c=np.linalg.norm(snap.v[mid], axis=1), cmap="magma", vmin=0, vmax=1.0)
        b.set_xlim(extent[0], extent[1])
        b.set_ylim(extent[2], extent[3])
        b.set_title("particles (speed, 0-1 m/s)", fontsize=8)
        b.set_yticks([])
        if vertical or row == 0:
            a.set_ylabel("z (mm)")
        else:
            a.set_yticks([])
        if not vertical or row == m - 1:
            a.set_xlabel("x (mm)", fontsize=8)
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8, extend="max",
                 label="particle speed (m/s), the particles within 6 mm of the mid-plane")
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, extend="min" if transient else "neither",
                 label=f"sigma_zz (Pa), {' x '.join(map(str, shape))} cells; the scale of the "
                       f"last stage")
    fig.savefig(FIGURES / png)
    plt.close(fig)
    print(f"wrote docs/figures/{png}")


def collapse_figure():
    """Fig. 21's analogue: sigma_zz and the particles at four stages of the collapse."""
    name = "sec8-collapse"
    if not finished(name) or not (OUT / name / "frames.h5").exists():
        return
    case = tomllib.loads((OUT / name / "case.toml").read_text())
    lo, hi = case["container"]["lo"], case["container"]["hi"]
    every_s = case["output"]["every"] * case["run"]["dt"]
    last = int(round(float(info_of(name)["time"]) / every_s)) - 1
    wanted = sorted({int(round(t / every_s)) - 1 for t in (0.06, 0.12, 0.2)} | {last})
    stage_figure(name, [k for k in wanted if k >= 0], lo, hi, (24, 1, 25),
                 "fig21_collapse_stages.png", vertical=True)


def main(argv=None):
    global OUT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="where the runs go (out/paper)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list")
    p = sub.add_parser("run")
    p.add_argument("names", nargs="+", help="case names, table prefixes (e.g. table2) or 'all'")
    p.add_argument("--force", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--jobs", type=int, default=1, help="cases run side by side (one a core)")
    sub.add_parser("report", help="the results files from the runs, then the document")
    sub.add_parser("doc", help="docs/reproduction.md from the committed results")
    sub.add_parser("figures", help="the study's figures into docs/figures")
    sub.add_parser("all", help="run every case (resumable), then report and figures")
    a = ap.parse_args(argv)
    if a.out is not None:
        OUT = a.out
    all_cases = cases()
    if a.cmd == "list":
        for name in all_cases:
            print(f"{name:24s} {status(name)}")
    elif a.cmd in ("run", "all"):
        names = ["all"] if a.cmd == "all" else a.names
        # a name is a case, or a group: every case it begins (table2, sec9, sec9-shape)
        chosen = [n for n in all_cases if "all" in names or any(
            n == x or (x not in all_cases and n.startswith(x + "-")) for x in names)]
        if not chosen:
            ap.error(f"no case matches {names}; see 'list'")
        jobs = getattr(a, "jobs", 1) if a.cmd == "run" else 2
        if jobs > 1 or a.cmd == "all":
            run_many(chosen, all_cases, jobs, force=getattr(a, "force", False))
        else:
            for name in chosen:
                run_case(name, all_cases[name], force=getattr(a, "force", False),
                         quiet=getattr(a, "quiet", False))
        if a.cmd == "all":
            report()
            figures()
            DOC.write_text(render_doc())
            print(f"wrote {DOC.relative_to(ROOT)}")
    elif a.cmd == "figures":
        figures()
    elif a.cmd == "doc":
        DOC.write_text(render_doc())
        print(f"wrote {DOC.relative_to(ROOT)}")
    else:
        report()


if __name__ == "__main__":
    main()
