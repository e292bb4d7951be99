"""The paper's study with refdem + stressgrid, as cases that anyone can rerun (issue 8).

    .venv/bin/python examples/paper/study.py list                # the cases and their status
    .venv/bin/python examples/paper/study.py run table2          # every case of a table
    .venv/bin/python examples/paper/study.py run table2-68       # one case
    .venv/bin/python examples/paper/study.py report              # the tables, from what has run
    .venv/bin/python examples/paper/study.py figures             # Figs. 10, 12-15 (7,200 bed)

Runs are resumable: a case whose ``final.h5`` exists and whose ``run.txt`` says it ended at
rest is not run again (``--force`` reruns it). Outputs go under ``out/paper/<case>/`` (ignored by
git); ``report`` writes ``out/paper/table2.csv`` and prints the tables as markdown.

Cases so far:
- ``table2-N``: monodisperse spheres of 1.5 mm (N = 68, 153, 600, 1176, 1536, 2400, 3456), the
  paper's material (Table 1: E = 4.5e10 Pa, nu = 0.25, rho = 2650, mu = 0.5, xi = 0.55),
  dt = 5e-7 s, deposited from a lattice into an open-top box until rest. The 1,536 case is the
  paper's (3 x 3 x 12 cm). The others use a square base of about sqrt(N / 1536) times its
  3 cm side: the paper does not give their containers.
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

SPHERES = """
[material]
youngs_modulus = 4.5e10
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
wall_friction = 0.5
damping_ratio = 0.55

[particles]
count = {n}
radius = 0.0015
seed = 7
placement = "lattice"
region = {{ lo = [0.0, 0.0, 0.0], hi = [{side}, {side}, {height}] }}

[container]
lo = [0.0, 0.0, 0.0]
hi = [{side}, {side}, {height}]
walls = ["x-", "x+", "y-", "y+", "z-"]

[run]
dt = 5e-7
until_rest = true
rest_speed = 1e-4
rest_force = 1e-3
max_time = 2.0
check_every = 2000

[output]
frames = false

[grid]
shape = [1, 1, 1]
"""


def table2_case(n):
    """The case text of the Table 2 bed of n spheres."""
    d = 0.003
    if n == 1536:
        side, height = 0.03, 0.12
    else:
        side = max(3, round(10 * math.sqrt(n / 1536))) * d     # 10 diameters for 1,536
        per_layer = int((side - 2.04 * 0.0015) // (2.04 * 0.0015)) + 1
        layers = math.ceil(n / per_layer ** 2)
        height = (layers + 1) * 2.04 * 0.0015 + 0.002
    return SPHERES.format(n=n, side=f"{side:.6g}", height=f"{height:.6g}")


# cases run under MPI on this many ranks (stress computed while running, per rank, reduced)
MPI_RANKS = {"table6-7200": 2}


def cases():
    out = {f"table2-{n}": table2_case(n) for n in TABLE2}
    # Table 6 / Fig. 10: the paper's 7,200-sphere deposition with its 3 x 3 x 4 compute grid
    out["table6-7200"] = (ROOT / "examples" / "deposit_7200.toml").read_text()
    return out


def status(name):
    run = OUT / name / "run.txt"
    if not (OUT / name / "final.h5").exists() or not run.exists():
        return "not run"
    info = dict(line.split(maxsplit=1) for line in run.read_text().splitlines())
    return "at rest" if info.get("at_rest") == "True" else "ran, not at rest"


def run_case(name, text, force=False, quiet=False):
    import refdem

    if status(name) == "at rest" and not force:
        print(f"{name}: done already (at rest); skipped", file=sys.stderr)
        return
    case = refdem.config.from_dict(tomllib.loads(text), source=f"{name}.toml")
    (OUT / name).mkdir(parents=True, exist_ok=True)
    (OUT / name / "case.toml").write_text(text)
    t = time.perf_counter()
    if name in MPI_RANKS:
        import subprocess

        mpiexec = Path(sys.executable).with_name("mpiexec")
        cmd = [str(mpiexec), "-n", str(MPI_RANKS[name]), sys.executable, "-m", "mpi4py", "-m",
               "refdem", "run", str(OUT / name / "case.toml"), "--out", str(OUT / name),
               "--force"] + (["--quiet"] if quiet else [])
        subprocess.run(cmd, check=True)
        print(f"{name}: {MPI_RANKS[name]} ranks, {status(name)}, "
              f"{time.perf_counter() - t:.0f} s wall", file=sys.stderr)
        return
    sim = refdem.Simulation(case, out_dir=OUT / name, progress=not quiet, overwrite=True)
    result = sim.run()
    print(f"{name}: {sim.n} particles, {result.steps} steps, t = {result.time:.3f} s, "
          f"{'at rest' if result.at_rest else 'NOT at rest'}, {time.perf_counter() - t:.0f} s "
          f"wall", file=sys.stderr)


def table2_rows():
    import stressgrid as sg

    rows = []
    for n in TABLE2:
        name = f"table2-{n}"
        if status(name) == "not run":
            continue
        snap = sg.read(OUT / name / "final.h5")
        table = sg.compare(snap, formulas=["weber", "bagi", "drescher"])
        info = dict(line.split(maxsplit=1) for line in
                    (OUT / name / "run.txt").read_text().splitlines())
        rows.append({"particles": n, "status": status(name),
                     "simulated_s": float(info["time"]), "wall_s": float(info["wall_seconds"]),
                     "weber_rai_pct": 100 * table.loc["weber", "rai"],
                     "bagi_rai_pct": 100 * table.loc["bagi", "rai"],
                     "drescher_rai_pct": 100 * table.loc["drescher", "rai"],
                     "bagi_szz": table.loc["bagi", "s_zz"], "weber_szz": table.loc["weber", "s_zz"],
                     "paper_weber_rai_pct": PAPER_TABLE2[n][0],
                     "paper_bagi_rai_pct": PAPER_TABLE2[n][1]})
    return rows


# the paper's Table 4 RAI (percent) on its 1,536 bed
PAPER_TABLE4 = {"bagi": 0.028, "weber": 5.2, "drescher": 94.7}


def table4():
    import stressgrid as sg

    if status("table2-1536") == "not run":
        return
    table = sg.compare(sg.read(OUT / "table2-1536" / "final.h5"))
    print("\nTable 4 (the 1,536 bed, every formula; Pa and percent)")
    print("| formula | s_xx | s_yy | s_zz | s_xz | s_zx | RAI % (paper) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for f, r in table.iterrows():
        paper = PAPER_TABLE4.get(f, "–")
        print(f"| {f} | {r['s_xx']:.1f} | {r['s_yy']:.1f} | {r['s_zz']:.1f} | {r['s_xz']:.2f} | "
              f"{r['s_zx']:.2f} | {100 * r['rai']:.3g} ({paper}) |")


def table6():
    """The per-grid Bagi tensors of the MPI run's 3 x 3 x 4 grid at rest: the central and an
    edge column, top to bottom, the RAI of every grid, and whether s_zz grows with depth."""
    import numpy as np
    import pandas as pd

    name = "table6-7200"
    if status(name) == "not run":
        return
    g = pd.read_csv(OUT / name / "grid_stress.csv")
    g = g[g["step"] == g["step"].max()]
    info = dict(line.split(maxsplit=1) for line in (OUT / name / "run.txt").read_text()
                .splitlines())
    print(f"\nTable 6 (7,200 spheres, 3 x 3 x 4 grid computed while running on "
          f"{info.get('ranks', '?')} ranks; {status(name)} after {float(info['time']):.3f} s "
          f"simulated, {float(info['wall_seconds']):.0f} s wall)")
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


def report():
    import pandas as pd

    rows = table2_rows()
    if not rows:
        print("nothing has run yet")
        return
    print("Table 2 (whole bed; RAI in percent; one core)")
    t = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    t.to_csv(OUT / "table2.csv", index=False)
    print("| particles | Weber RAI % (paper) | Bagi RAI % (paper) | Drescher RAI % | "
          "Bagi s_zz Pa | settled after | run time |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['particles']:,} | {r['weber_rai_pct']:.2f} ({r['paper_weber_rai_pct']}) | "
              f"{r['bagi_rai_pct']:.1e} ({r['paper_bagi_rai_pct']:.1e}) | "
              f"{r['drescher_rai_pct']:.1f} | {r['bagi_szz']:.1f} | {r['simulated_s']:.3f} s | "
              f"{r['wall_s']:.0f} s |")
    table4()
    table6()


FIGURES = ROOT / "docs" / "figures"


def figures():
    """Figs. 10 and 12-15 for the 7,200 bed, through stressgrid's CLI, into docs/figures."""
    import subprocess

    name = "table6-7200"
    if status(name) == "not run":
        print(f"{name} has not run")
        return
    sgcli = str(Path(sys.executable).with_name("stressgrid"))
    final = str(OUT / name / "final.h5")
    FIGURES.mkdir(parents=True, exist_ok=True)
    jobs = [("fig10_szz_3x3x4_y.png", ["--shape", "3x3x4", "--slice", "y"]),
            ("fig12_szz_9x9x12_y_contour.png", ["--shape", "9x9x12", "--slice", "y"]),
            ("fig13_szz_9x9x12_y_zebra.png", ["--shape", "9x9x12", "--slice", "y", "--style",
                                               "zebra"]),
            ("fig14_szz_9x9x12_z.png", ["--shape", "9x9x12", "--slice", "z"]),
            ("fig15_szz_9x9x12_isosurface.png", ["--shape", "9x9x12", "--isosurface", "-600"])]
    for png, args in jobs:
        subprocess.run([sgcli, "plot", final, "--component", "zz", *args, "-o",
                        str(FIGURES / png), "--force"], check=True)
        print(f"wrote docs/figures/{png}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list")
    p = sub.add_parser("run")
    p.add_argument("names", nargs="+", help="case names or table prefixes (e.g. table2)")
    p.add_argument("--force", action="store_true")
    p.add_argument("--quiet", action="store_true")
    sub.add_parser("report")
    sub.add_parser("figures", help="Figs. 10 and 12-15 of the 7,200 bed into docs/figures")
    a = ap.parse_args(argv)
    all_cases = cases()
    if a.cmd == "list":
        for name in all_cases:
            print(f"{name:14s} {status(name)}")
    elif a.cmd == "run":
        chosen = [n for n in all_cases if any(n == x or n.startswith(x + "-") for x in a.names)]
        if not chosen:
            ap.error(f"no case matches {a.names}; see 'list'")
        for name in chosen:
            run_case(name, all_cases[name], force=a.force, quiet=a.quiet)
    elif a.cmd == "figures":
        figures()
    else:
        report()


if __name__ == "__main__":
    main()
