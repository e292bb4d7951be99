"""Laboratory tests with refdem on the paper's 1,536-sphere bed: an oedometer (K0) and an isotropic
compression followed by a drained triaxial test, with the seven formulas' stress set beside the
stress the walls apply all through; and the same triaxial test without walls, in a periodic cell
(``periodic``: 1,000 spheres, no bed needed).

First deposit the bed (about 3 minutes on one core), then run the tests (about 2 minutes):

    .venv/bin/refdem run examples/deposit_1536.toml
    .venv/bin/python examples/lab/lab_tests.py all        # or: oedometer | triaxial | figures

Results go to examples/lab/results/*.csv (committed), figures to docs/figures/lab/*.png, and the
runs' own outputs (walls.csv, final.h5, ...) to out/lab/. docs/lab-tests.md describes them.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import refdem
import stressgrid as sg

ROOT = Path(__file__).resolve().parents[2]
LAB = ROOT / "examples" / "lab"
RESULTS = LAB / "results"
FIGURES = ROOT / "docs" / "figures" / "lab"
OUT = ROOT / "out" / "lab"
BED = ROOT / "out" / "deposit_1536" / "final.h5"
SIDES = ("x-", "x+", "y-", "y+")
P0 = 100e3                      # Pa: the confining stress of both tests


def _bed_box(bed):
    """The box of a deposited bed: the extent of its particles (the faces of its walls)."""
    snap = sg.read(bed)
    r = snap.semi.max(axis=1)[:, None]
    return (snap.x - r).min(axis=0), (snap.x + r).max(axis=0)


def oedometer(bed=BED):
    """The TOML case examples/lab/oedometer.toml run as it is (its lid a servo ramped to
    100 kPa, the side walls fixed), then K0 = sigma_h / sigma_v from its walls.csv."""
    case = refdem.config.load(LAB / "oedometer.toml")
    t0 = time.perf_counter()
    result = refdem.Simulation.from_config(case, out_dir=OUT / "oedometer",
                                           overwrite=True).run()
    log = pd.read_csv(OUT / "oedometer" / "walls.csv")
    wide = log.pivot(index="time", columns="wall", values="stress")
    table = pd.DataFrame({
        "time": wide.index, "sigma_v": wide["z+"].to_numpy(),
        "sigma_v_floor": wide["z-"].to_numpy(),
        "sigma_h": wide[list(SIDES)].mean(axis=1).to_numpy()})
    lid = log[log.wall == "z+"].set_index("time")
    table["lid_position"] = lid.position.to_numpy()
    table["k0"] = table.sigma_h / table.sigma_v.where(table.sigma_v > 0)
    table.to_csv(RESULTS / "oedometer.csv", index=False, float_format="%.6g")
    print(f"oedometer: {result.steps} steps in {time.perf_counter() - t0:.0f} s; final "
          f"sigma_v {table.sigma_v.iloc[-1]:.4g} Pa, sigma_h {table.sigma_h.iloc[-1]:.4g} Pa, "
          f"K0 {table.k0.iloc[-1]:.3f}")
    return table


def _triaxial_sim(bed, material):
    """The bed in the box of its walls, closed by a lid 1 mm above it, without gravity (at
    100 kPa the weight is 0.3 % of the stress), smooth walls, local damping 0.3."""
    lo, hi = _bed_box(bed)
    case = {
        "material": {**material, "wall_friction": 0.0, "local_damping": 0.3},
        "particles": {"from": str(bed)},
        "container": {"lo": lo.tolist(), "hi": [hi[0], hi[1], hi[2] + 0.001],
                      "walls": ["x-", "x+", "y-", "y+", "z-", "z+"]},
        "run": {"dt": 5e-7, "gravity": [0.0, 0.0, 0.0], "steps": 1},
        "output": {"every": 0},
    }
    return refdem.Simulation.from_config(case, out_dir=OUT / "triaxial", overwrite=True,
                                         progress=False)


def _row(sim, stage, box0):
    """The walls' stresses, the strains and the seven formulas' whole-sample stress now."""
    walls = {r["wall"]: r for r in sim.wall_rows()}
    lo, hi = sim.walls.box()
    lo0, hi0 = box0
    h, h0 = hi[2] - lo[2], hi0[2] - lo0[2]
    vol, vol0 = float(np.prod(hi - lo)), float(np.prod(hi0 - lo0))
    s1 = 0.5 * (walls["z+"]["stress"] + walls["z-"]["stress"])
    s3 = float(np.mean([walls[w]["stress"] for w in SIDES]))
    row = {"stage": stage, "step": sim.step, "time": sim.time, "axial_strain": (h0 - h) / h0,
           "volumetric_strain": (vol0 - vol) / vol0, "sigma_1": s1, "sigma_3": s3,
           "q": s1 - s3, "phi_mobilised": math.degrees(math.asin(
               max(min((s1 - s3) / (s1 + s3), 1.0), -1.0))) if s1 + s3 > 0 else float("nan")}
    rms, worst = sim.rest_measures()
    row.update(rms_speed=rms, max_unbalanced=worst)
    snap = sim.snapshot()
    table = sg.compare(snap, region=(lo, hi), volume=vol)     # tension positive, Pa
    for name in sg.FORMULAS:
        s = table.loc[name]
        row[f"{name}_szz"] = -s["s_zz"]                        # compression positive, as walls
        row[f"{name}_sh"] = -0.5 * (s["s_xx"] + s["s_yy"])
        row[f"{name}_rai"] = s["rai"]
    return row


# the paper's material (examples/deposit_1536.toml)
MATERIAL = {"youngs_modulus": 4.5e10, "poisson_ratio": 0.25, "density": 2650.0,
            "friction": 0.5, "damping_ratio": 0.55}


def triaxial(bed=BED, every=2000, axial=0.15, rate=0.05, material=MATERIAL, hold_until=0.3,
             results=None):
    """Isotropic compression of the bed to 100 kPa by five servo walls (the floor held), then a
    drained triaxial test: the lid moves in at ``rate`` m/s while the four side walls hold
    100 kPa, to ``axial`` strain. The isotropic stage ends when it holds, or at ``hold_until``
    s. The table goes to ``results`` (default examples/lab/results/triaxial.csv)."""
    sim = _triaxial_sim(bed, material)
    box0 = sim.walls.box()
    ramp = [[0.0, 0.0], [0.02, P0]]
    for name in (*SIDES, "z+"):
        sim.set_wall_motion(name, stress=ramp, max_speed=0.05)
    rows = []
    t0 = time.perf_counter()
    # stage 1: isotropic compression, then held until every wall is within 1 % of 100 kPa and
    # the sample is nearly still (rms speed below 5e-4 m/s: it creeps on for long after)
    while True:
        sim.advance(every)
        rows.append(_row(sim, "isotropic", box0))
        r = rows[-1]
        done = sim.time > 0.02 and abs(r["sigma_1"] / P0 - 1) < 0.01 and \
            abs(r["sigma_3"] / P0 - 1) < 0.01 and r["rms_speed"] < 5e-4
        if done or sim.time > hold_until:
            break
    state = "held" if done else f"stopped at t = {hold_until:g} s before holding"
    print(f"isotropic: {state} "
          f"{P0:g} Pa at t = {sim.time:.4f} s ({time.perf_counter() - t0:.0f} s): sigma_1 "
          f"{r['sigma_1']:.5g} Pa, sigma_3 {r['sigma_3']:.5g} Pa, rms speed "
          f"{r['rms_speed']:.2g} m/s")
    # stage 2: the lid at constant speed, the sides at constant stress
    box1 = sim.walls.box()
    sim.set_wall_motion("z+", velocity=rate)
    h1 = box1[1][2] - box1[0][2]
    steps = int(round(axial * h1 / rate / sim.prm[0]))
    table = _shear(sim, steps, every, rows, lambda: _row(sim, "triaxial", box1), "triaxial",
                   results or RESULTS / "triaxial.csv")
    return table


def _shear(sim, steps, every, rows, row, label, results):
    """The shearing stage: ``steps`` steps in chunks of ``every``, a ``row()`` after each (a
    progress line with the rate and time left every 10), the table of all ``rows`` written to
    ``results``, and its peak printed."""
    t1 = time.perf_counter()
    done = 0
    while done < steps:
        n = min(every, steps - done)
        sim.advance(n)
        done += n
        rows.append(row())
        if len(rows) % 10 == 0:
            rate_now = done / (time.perf_counter() - t1)
            print(f"{label}: axial strain {rows[-1]['axial_strain']:.4f}, q = "
                  f"{rows[-1]['q']:.4g} Pa, {rate_now:.0f} steps/s, ETA "
                  f"{(steps - done) / rate_now:.0f} s", file=sys.stderr)
    table = pd.DataFrame(rows)
    table.to_csv(results, index=False, float_format="%.6g")
    tri = table[table.stage == "triaxial"]
    peak = tri.loc[tri.q.idxmax()]
    print(f"{label}: peak q {peak.q:.4g} Pa at axial strain {peak.axial_strain:.4f}, "
          f"phi_peak {peak.phi_mobilised:.1f} deg; at the end phi {tri.phi_mobilised.iloc[-1]:.1f}"
          f" deg, volumetric strain {tri.volumetric_strain.iloc[-1]:.4f}; sigma_3 within "
          f"{100 * (tri.sigma_3 / P0 - 1).abs().max():.2f} % of 100 kPa")
    return table


def _cell_row(sim, stage, lengths0):
    """The periodic cell's stresses and strains now, and Weber's and Bagi's stress of the
    whole cell (with no boundary, the boundary formulas have nothing to sum)."""
    cell = {r["axis"]: r for r in sim.cell_rows()}
    L = np.array([cell[a]["length"] for a in "xyz"])
    s1 = cell["z"]["stress"]
    s3 = 0.5 * (cell["x"]["stress"] + cell["y"]["stress"])
    row = {"stage": stage, "step": sim.step, "time": sim.time,
           "axial_strain": 1.0 - L[2] / lengths0[2],
           "volumetric_strain": 1.0 - float(np.prod(L / lengths0)), "sigma_1": s1,
           "sigma_3": s3, "q": s1 - s3,
           "phi_mobilised": math.degrees(math.asin(max(min((s1 - s3) / (s1 + s3), 1.0), -1.0)))
           if s1 + s3 > 0 else float("nan")}
    rms, worst = sim.rest_measures()
    row.update(rms_speed=rms, max_unbalanced=worst)
    snap = sim.snapshot()
    lo, hi = snap.meta["domain"]
    for name in ("weber", "bagi"):
        s = sg.stress(snap, name, sg.Box(lo, hi))
        row[f"{name}_szz"] = -s[2, 2]
        row[f"{name}_sh"] = -0.5 * (s[0, 0] + s[1, 1])
    return row


def periodic(every=4000, axial=0.15, rate=1.0, hold_until=0.2, results=None):
    """The triaxial test without walls: examples/lab/periodic_triaxial.toml's isotropic
    compression by the cell's servo until every axis holds 100 kPa within 0.1 % and the rms
    speed is below 1e-4 m/s (or ``hold_until`` s), then z shortened at the true strain
    ``rate`` (1/s) while x and y hold 100 kPa, to ``axial`` strain. The table goes to
    ``results`` (default examples/lab/results/periodic_triaxial.csv). The rms speed of the
    compressed cell stays near 3e-4 m/s (rattlers: loose particles without gravity fly on
    undamped), so the stage ends at ``hold_until`` with the stresses held."""
    case = refdem.config.load(LAB / "periodic_triaxial.toml")
    sim = refdem.Simulation.from_config(case, out_dir=OUT / "periodic_triaxial",
                                        overwrite=True, progress=False)
    lengths0 = sim.cell.arrays.length.copy()
    rows = []
    t0 = time.perf_counter()
    while True:
        sim.advance(every)
        rows.append(_cell_row(sim, "isotropic", lengths0))
        r = rows[-1]
        done = abs(r["sigma_1"] / P0 - 1) < 1e-3 and abs(r["sigma_3"] / P0 - 1) < 1e-3 and \
            r["rms_speed"] < 1e-4
        if done or sim.time > hold_until:
            break
    state = "held" if done else f"stopped at t = {hold_until:g} s before holding"
    print(f"periodic isotropic: {state} {P0:g} Pa at t = {sim.time:.4f} s "
          f"({time.perf_counter() - t0:.0f} s): solid fraction "
          f"{_solid_fraction(sim):.3f}, rms speed {r['rms_speed']:.2g} m/s")
    lengths1 = sim.cell.arrays.length.copy()
    sim.set_cell_motion("z", rate=-rate)
    steps = int(round(-math.log(1.0 - axial) / rate / sim.prm[0]))
    return _shear(sim, steps, every, rows, lambda: _cell_row(sim, "triaxial", lengths1),
                  "periodic triaxial", results or RESULTS / "periodic_triaxial.csv")


def _solid_fraction(sim):
    st = sim.state
    n = st.nown
    return float(np.sum(4.0 / 3.0 * np.pi * st.radius[:n] ** 3) /
                 np.prod(sim.cell.arrays.length))


def figures():
    """docs/figures/lab/*.png from the committed results."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    FIGURES.mkdir(parents=True, exist_ok=True)
    tri = pd.read_csv(RESULTS / "triaxial.csv")
    t = tri[tri.stage == "triaxial"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].plot(100 * t.axial_strain, t.q / 1e3)
    axes[0].set_ylabel("deviator q = σ1 − σ3 (kPa)")
    axes[1].plot(100 * t.axial_strain, 100 * t.volumetric_strain)
    axes[1].set_ylabel("volumetric strain (%, compression positive)")
    axes[2].plot(100 * t.axial_strain, t.phi_mobilised)
    axes[2].set_ylabel("mobilised friction angle (°)")
    for ax in axes:
        ax.set_xlabel("axial strain (%)")
        ax.grid(alpha=0.3)
    fig.suptitle("drained triaxial test at σ3 = 100 kPa, 1,536 spheres (walls' stresses)")
    fig.tight_layout()
    fig.savefig(FIGURES / "triaxial.png", dpi=110)
    plt.close(fig)

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for name, style in zip(sg.FORMULAS, ("-", "--", "-", ":", "-.", "--", ":")):
        left.plot(100 * t.axial_strain, t[f"{name}_szz"] / 1e3, style, label=name)
        right.plot(100 * t.axial_strain, t[f"{name}_sh"] / 1e3, style, label=name)
    left.plot(100 * t.axial_strain, t.sigma_1 / 1e3, "k", lw=2.5, alpha=0.4,
              label="walls: σ1 (lid and floor)")
    right.plot(100 * t.axial_strain, t.sigma_3 / 1e3, "k", lw=2.5, alpha=0.4,
               label="walls: σ3 (sides)")
    left.set_ylabel("vertical stress −σ_zz (kPa)")
    right.set_ylabel("horizontal stress −(σ_xx + σ_yy)/2 (kPa)")
    for ax in (left, right):
        ax.set_xlabel("axial strain (%)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("the seven formulas over the whole sample against the walls' stress")
    fig.tight_layout()
    fig.savefig(FIGURES / "triaxial_formulas.png", dpi=110)
    plt.close(fig)

    oed = pd.read_csv(RESULTS / "oedometer.csv")
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    left.plot(oed.time, oed.sigma_v / 1e3, label="σ_v (lid)")
    left.plot(oed.time, oed.sigma_v_floor / 1e3, label="σ_v (floor)")
    left.plot(oed.time, oed.sigma_h / 1e3, label="σ_h (sides)")
    left.set_xlabel("t (s)")
    left.set_ylabel("kPa")
    left.legend()
    loaded = oed[oed.sigma_v > 0.1 * oed.sigma_v.max()]
    right.plot(loaded.sigma_v / 1e3, loaded.k0)
    right.set_xlabel("σ_v (kPa)")
    right.set_ylabel("K0 = σ_h / σ_v")
    for ax in (left, right):
        ax.grid(alpha=0.3)
    fig.suptitle("oedometer: 1,536 spheres, smooth walls, lid ramped to 100 kPa")
    fig.tight_layout()
    fig.savefig(FIGURES / "oedometer.png", dpi=110)
    plt.close(fig)

    per = pd.read_csv(RESULTS / "periodic_triaxial.csv")
    p = per[per.stage == "triaxial"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].plot(100 * t.axial_strain, t.q / 1e3, label="walls, 1,536 spheres")
    axes[0].plot(100 * p.axial_strain, p.q / 1e3, label="periodic cell, 1,000 spheres")
    axes[0].set_ylabel("deviator q = σ1 − σ3 (kPa)")
    axes[0].legend(fontsize=8)
    axes[1].plot(100 * t.axial_strain, 100 * t.volumetric_strain)
    axes[1].plot(100 * p.axial_strain, 100 * p.volumetric_strain)
    axes[1].set_ylabel("volumetric strain (%, compression positive)")
    axes[2].plot(100 * t.axial_strain, t.phi_mobilised)
    axes[2].plot(100 * p.axial_strain, p.phi_mobilised)
    axes[2].set_ylabel("mobilised friction angle (°)")
    for ax in axes:
        ax.set_xlabel("axial strain (%)")
        ax.grid(alpha=0.3)
    fig.suptitle("drained triaxial tests at σ3 = 100 kPa: with walls, and in a periodic cell "
                 "(cell stresses)")
    fig.tight_layout()
    fig.savefig(FIGURES / "periodic_triaxial.png", dpi=110)
    plt.close(fig)
    print(f"figures in {FIGURES}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("oedometer", "triaxial", "periodic", "figures", "all"))
    ap.add_argument("--bed", type=Path, default=BED, help="the deposited bed (final.h5)")
    args = ap.parse_args(argv)
    if args.what not in ("figures", "periodic") and not args.bed.exists():
        sys.exit(f"lab_tests: {args.bed} does not exist: run "
                 f"`.venv/bin/refdem run examples/deposit_1536.toml` first")
    RESULTS.mkdir(parents=True, exist_ok=True)
    OUT.mkdir(parents=True, exist_ok=True)
    if args.what in ("oedometer", "all"):
        oedometer(args.bed)
    if args.what in ("triaxial", "all"):
        triaxial(args.bed)
    if args.what in ("periodic", "all"):
        periodic()
    if args.what in ("figures", "all"):
        figures()


if __name__ == "__main__":
    main()
