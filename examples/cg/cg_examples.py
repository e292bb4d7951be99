"""The worked examples of docs/coarse-graining.md: figures in docs/figures/cg/, numbers in
examples/cg/results/.

    .venv/bin/python examples/cg/cg_examples.py bed         # the bundled LIGGGHTS bed (20 s)
    .venv/bin/python examples/cg/cg_examples.py deposition  # a refdem deposition (40 s)
    .venv/bin/python examples/cg/cg_examples.py all

bed: the depth profile against the weight above and the side walls' share, the choice of the
width (a scan of the profile and of two depths against w), box cells against the kernel, and a
vertical section. deposition: runs examples/cg/deposition.toml (coarse-graining in the run) and
draws the profile at several times, with a time average over the last frames.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import stressgrid as sg

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FIG = ROOT / "docs" / "figures" / "cg"
RES = HERE / "results"
BED = ROOT / "data" / "liggghts_bed"
LO, HI = np.array([0.0, 0.0, -0.001]), np.array([0.021, 0.021, 0.03])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_bed():
    return sg.read(BED / "bed.atoms.dump", format="liggghts", contacts=BED / "bed.pairs.dump",
                   walls=BED / "bed.walls.dump", input=BED / "in.bed")


def profile(snap, width, kernel="lucy", n=310):
    return sg.coarse_grain(snap, kernel, width, mesh=n, dims="z", bounds=(LO, HI))


def _above(field):
    """∫ from z to the top of (rho g_z + t_z) and of rho g_z alone (the midpoint rule of the
    mesh)."""
    z = field.coordinates[0, 0, :, 2]
    h = z[1] - z[0]
    body = field.body_force[0, 0, :, 2]
    load = body + field.traction[0, 0, :, 2]

    def up(a):
        return np.cumsum((a * h)[::-1])[::-1] - 0.5 * a * h
    return z, up(load), up(body)


def bed():
    plt = _plt()
    snap = read_bed()
    FIG.mkdir(parents=True, exist_ok=True)
    RES.mkdir(parents=True, exist_ok=True)
    r = float(snap.bounding_radius.mean())
    # 1. the profile against the weight above it
    f = profile(snap, 2 * r)
    z, load, body = _above(f)
    szz = f.stress[0, 0, :, 2, 2]
    table = pd.DataFrame({"z": z, "szz": szz, "weight_less_walls": load, "weight": body,
                          "density": f.density[0, 0], "solid_fraction": f.solid_fraction[0, 0],
                          "tz_walls": f.traction[0, 0, :, 2]})
    table.to_csv(RES / "bed_profile.csv", index=False)
    inside = z > 2e-3
    print(f"bed profile, Lucy w = {2 * r * 1e3:.1f} mm: |σzz - ∫(ρg + t)| <= "
          f"{np.abs(szz - load)[inside].max():.3g} Pa of {np.abs(szz).max():.4g} Pa; side walls "
          f"carry {100 * (1 - load[inside][0] / body[inside][0]):.2f} % at z = "
          f"{z[inside][0] * 1e3:.2f} mm")
    fig, ax = plt.subplots(1, 2, figsize=(9, 5), sharey=True)
    ax[0].plot(-szz, z * 1e3, lw=2, label="−σ_zz (coarse-grained, Lucy, w = 2 r̄)")
    ax[0].plot(-body, z * 1e3, "--", label="weight above: −∫ ρ g_z dz")
    ax[0].plot(-load, z * 1e3, ":", lw=2, label="weight above less the side walls' share")
    ax[0].set_xlabel("[Pa]")
    ax[0].set_ylabel("z [mm]")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(f.solid_fraction[0, 0], z * 1e3, label="solid fraction")
    ax[1].plot(table["tz_walls"] / np.abs(f.body_force[0, 0, :, 2]).max(), z * 1e3,
               label="wall traction t_z / max ρ|g|")
    ax[1].set_xlabel("[-]")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.suptitle("300 settled spheres (LIGGGHTS, data/liggghts_bed): depth profiles")
    fig.savefig(FIG / "bed_profile.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    # 2. the width: the profile and two depths against w
    widths = np.array([0.5, 1, 1.5, 2, 3, 4, 6]) * r
    rows = []
    fig, ax = plt.subplots(1, 2, figsize=(10, 5))
    for w in widths:
        g = profile(snap, w)
        zz = g.stress[0, 0, :, 2, 2]
        ax[0].plot(-zz, z * 1e3, lw=1.2, label=f"w = {w / r:g} r̄")
        row = {"width_over_r": w / r, "width": w}
        for depth in (0.005, 0.010):
            k = int(np.argmin(np.abs(z - depth)))
            row[f"szz_at_{int(depth * 1e3)}mm"] = zz[k]
            row[f"density_at_{int(depth * 1e3)}mm"] = g.density[0, 0, k]
        rows.append(row)
    scan = pd.DataFrame(rows)
    scan.to_csv(RES / "width_scan.csv", index=False)
    ax[0].set_xlabel("−σ_zz [Pa]")
    ax[0].set_ylabel("z [mm]")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    for depth, mk in ((5, "o-"), (10, "s-")):
        ax[1].plot(scan["width_over_r"], -scan[f"szz_at_{depth}mm"], mk, label=f"z = {depth} mm")
    ax[1].set_xlabel("kernel width w / r̄ (Lucy: its radius)")
    ax[1].set_ylabel("−σ_zz [Pa]")
    ax[1].grid(alpha=0.3)
    ax[1].legend()
    fig.suptitle("Choosing the width: below about a particle radius the profile follows the "
                 "layers; from 2 r̄ on it hardly moves", fontsize=10)
    fig.savefig(FIG / "width_scan.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(scan.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    # 3. box cells (Bagi, 1 x 1 x k cells) against the kernel
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(-szz, z * 1e3, lw=2, label="coarse-grained (Lucy, w = 2 r̄)")
    for k, style in ((6, "-"), (15, "-")):
        grid = sg.grid_stress(snap, "bagi", (1, 1, k), bounds=(LO, HI))
        edges = grid.grid.edges(2)
        vals = -grid.sigma[0, 0, :, 2, 2]
        ax.stairs(vals, edges * 1e3, orientation="horizontal", label=f"Bagi, {k} cells",
                  baseline=None)
    ax.set_xlabel("−σ_zz [Pa]")
    ax.set_ylabel("z [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Box cells and a kernel on the same bed", fontsize=10)
    fig.savefig(FIG / "cells_vs_kernel.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    # 4. a vertical section (y averaged)
    sec = sg.coarse_grain(snap, "lucy", 2 * r, mesh=(42, 62), dims="xz", bounds=(LO, HI))
    sec.to_table(RES / "bed_section.csv", overwrite=True)
    from stressgrid.output.cg import plot_cg

    plot_cg(sec, FIG / "bed_section.png", quantity="s_zz", overwrite=True,
            title="σ_zz of the bed, y averaged (Lucy, w = 2 r̄)")


def deposition():
    plt = _plt()
    out = ROOT / "out" / "cg_deposition"
    subprocess.run([sys.executable, "-m", "refdem", "run", str(HERE / "deposition.toml"),
                    "--out", str(out), "--force", "--quiet"], check=True)
    cg = pd.read_csv(out / "cg.csv")
    times = sorted(cg["time"].unique())
    pick = [times[k] for k in np.linspace(0, len(times) - 1, 6).round().astype(int)]
    fig, ax = plt.subplots(1, 2, figsize=(10, 5), sharey=True)
    for t in pick:
        rows = cg[cg["time"] == t]
        ax[0].plot(-rows["szz"], rows["z"] * 1e3, label=f"t = {t:.2f} s")
        ax[1].plot(rows["solid_fraction"], rows["z"] * 1e3, label=f"t = {t:.2f} s")
    # the time average of the last frames, from the frames the run wrote
    frames = sg.open(out / "frames.h5")
    last = range(len(frames))[-5:]
    avg = sg.coarse_grain_frames((frames[k] for k in last), "lucy", 0.003, mesh=48, dims="z",
                                 bounds=((0, 0, 0), (0.015, 0.015, 0.06)))
    z = avg.coordinates[0, 0, :, 2]
    ax[0].plot(-avg.stress[0, 0, :, 2, 2], z * 1e3, "k--", lw=2,
               label=f"average of the last {len(last)} frames")
    ax[0].set_xlabel("−σ_zz [Pa]")
    ax[0].set_ylabel("z [mm]")
    ax[1].set_xlabel("solid fraction")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("refdem deposition of 300 spheres: coarse-grained in the run (cg.csv)",
                 fontsize=10)
    fig.savefig(FIG / "deposition_profiles.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    summary = cg[cg["time"] == times[-1]][["z", "szz", "density", "solid_fraction"]]
    summary.to_csv(RES / "deposition_final_profile.csv", index=False)
    print(f"deposition: {len(times)} frames in cg.csv; final bottom σ_zz "
          f"{summary['szz'].min():.4g} Pa; weight/area "
          f"{-300 * 2650 * 4 / 3 * np.pi * 0.0015 ** 3 * 9.81 / 0.015 ** 2:.4g} Pa")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "all"
    if what in ("bed", "all"):
        bed()
    if what in ("deposition", "all"):
        deposition()
