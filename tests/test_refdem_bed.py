"""A small bed deposited and settled by refdem: the run's outputs and the statics at rest."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import refdem
import stressgrid as sg

pytestmark = pytest.mark.slow  # more than about 5 s (make test-fast leaves it out)

CASE = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
wall_friction = 0.5
damping_ratio = 0.55

[particles]
count = 160
radius = 0.0015
seed = 11
placement = "lattice"
region = {{ lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.06] }}

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.012, 0.012, 0.06]

[run]
dt = 1e-5
until_rest = true
rest_speed = 1e-4
rest_force = 1e-3
max_time = 3.0
check_every = 500

[output]
dir = "{out}"
every = 10000

[grid]
shape = [2, 2, 3]
"""


# the settled-bed checks of issue 5 on about 1,000 spheres, in a 30 mm x 30 mm box
BED_CASE = CASE.replace("count = 160", "count = 1000").replace(
    "hi = [0.012, 0.012, 0.06]", "hi = [0.03, 0.03, 0.06]")


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    out = tmp_path_factory.mktemp("bed")
    case = out / "case.toml"
    case.write_text(BED_CASE.format(out=out / "run"))
    exe = Path(sys.executable).with_name("refdem")
    r = subprocess.run([str(exe), "run", str(case)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return out / "run", r


def test_run_outputs(bed):
    out, r = bed
    assert "at rest" in r.stdout and "particle-steps/s" in r.stdout
    for name in ("frames.h5", "final.h5", "energy.csv", "grid_stress.csv"):
        assert (out / name).exists(), name
    energy = pd.read_csv(out / "energy.csv")
    assert {"kinetic", "rotational", "elastic", "gravitational", "damping", "friction",
            "total"} <= set(energy.columns)
    # the energy log balances: the total (kinetic + rotational + elastic + gravitational +
    # dissipated) stays within 6 % of the energy gravity released. Not exact: dissipation is
    # summed with half-step velocities, and a Mindlin spring of changing stiffness is not
    # conservative (docs/refdem.md)
    e = energy.iloc[-1]
    released = energy["gravitational"].iloc[0] - e["gravitational"]
    assert abs(e["total"] - energy["total"].iloc[0]) < 0.06 * released
    assert e["damping"] > 0 and e["friction"] > 0
    grid = pd.read_csv(out / "grid_stress.csv")
    assert len(grid) % 12 == 0 and "s_zz" in grid


def test_settled_bed_statics(bed):
    out, _ = bed
    snap = sg.read(out / "final.h5")
    checks = sg.self_checks(snap)
    assert checks["at_rest"] and checks["residual"] < 1e-9     # a = F/m of the same step
    # the walls carry the weight: vertical wall forces sum to the total weight
    fz = snap.wall_contacts["fz"].sum()
    weight = snap.mass.sum() * 9.81
    assert fz == pytest.approx(weight, rel=1e-3)
    t = sg.compare(snap)
    assert t.loc["bagi", "rai"] < 1e-3
    assert t.loc["weber", "rai"] >= 10 * t.loc["bagi", "rai"]
    # stressgrid's grid on the final state and on the last frame agrees with the in-run
    # grid_stress.csv of the same steps (its last rows are the final state's)
    grid = pd.read_csv(out / "grid_stress.csv")
    assert grid["step"].max() == snap.meta["step"]
    frames = sg.open(out / "frames.h5")
    assert snap.n_particles == 1000
    for state in (snap, frames[-1]):
        rows = grid[grid["step"] == state.meta["step"]]
        f = sg.grid_stress(state, "bagi", (2, 2, 3))
        np.testing.assert_allclose(rows["s_zz"].to_numpy(), f.sigma[..., 2, 2].ravel(),
                                   rtol=1e-9)


def test_existing_outputs_are_kept(bed, tmp_path):
    out, _ = bed
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(out=out))
    before = (out / "final.h5").read_bytes()
    exe = Path(sys.executable).with_name("refdem")
    r = subprocess.run([str(exe), "run", str(case)], capture_output=True, text=True)
    assert r.returncode == 1 and "exists; not overwritten" in r.stderr
    assert (out / "final.h5").read_bytes() == before


def test_check_command(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(out=tmp_path / "x"))
    exe = Path(sys.executable).with_name("refdem")
    r = subprocess.run([str(exe), "check", str(case)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Rayleigh time" in r.stdout and "160" in r.stdout
    case.write_text(CASE.format(out=tmp_path / "x").replace("friction = 0.5\nwall", "friction = -1\nwall"))
    r = subprocess.run([str(exe), "check", str(case)], capture_output=True, text=True)
    assert r.returncode == 1 and "[material.friction] = -1.0 is out of range" in r.stderr


def test_issue_case_runs_as_written(tmp_path):
    """The 1,536-sphere case of the issue text, verbatim, builds and steps."""
    text = (Path(__file__).resolve().parents[1] / "examples" / "deposit_1536.toml").read_text()
    text = text.replace('dir = "out/deposit_1536"', 'dir = "out"')
    case = tmp_path / "case.toml"
    case.write_text(text)
    sim = refdem.Simulation.from_config(case, out_dir=tmp_path / "out", progress=False)
    assert sim.n == 1536
    sim.advance(200)
    assert np.all(np.isfinite(sim.x)) and sim.x[:, 2].max() < 0.12
    assert sim.rayleigh == pytest.approx(1.971e-6, rel=1e-3)     # dt = 0.25 T_R (SPEC §5)


def test_placements_and_sizes(tmp_path):
    base = dict(material=dict(youngs_modulus=1e7, poisson_ratio=0.25, density=2650.0),
                container=dict(lo=[0, 0, 0], hi=[0.02, 0.02, 0.05]),
                run=dict(dt=1e-5, steps=10))
    sieve = [{"size": 0.001, "fraction": 0.5}, {"size": 0.002, "fraction": 0.5}]
    for placement, radius in (("random", [0.001, 0.002]), ("lattice", sieve), ("random", sieve)):
        case = dict(base, particles=dict(count=120, radius=radius, seed=5, placement=placement,
                                         region=dict(lo=[0, 0, 0], hi=[0.02, 0.02, 0.05])))
        sim = refdem.Simulation.from_config(case, progress=False)
        d = np.linalg.norm(sim.x[:, None] - sim.x[None], axis=2) + np.eye(sim.n)
        rr = sim.radius[:, None] + sim.radius[None]
        assert np.all(d >= rr * (1 - 1e-9)), placement          # no initial overlap
        assert sim.radius.min() >= 0.001 and sim.radius.max() <= 0.002
    # the sieve's fractions are by mass: as many kilograms of small as of large spheres
    case = dict(base, particles=dict(count=3000, radius=sieve, seed=1, placement="random",
                                     region=dict(lo=[0, 0, 0], hi=[0.2, 0.2, 0.2])),
                container=dict(lo=[0, 0, 0], hi=[0.2, 0.2, 0.2]))
    sim = refdem.Simulation.from_config(case, progress=False)
    small = sim.mass[sim.radius < 0.0015].sum()
    assert small / sim.mass.sum() == pytest.approx(0.5, abs=0.1)
    # lift raises the placement region
    lifted = dict(base, particles=dict(count=20, radius=0.001, lift=0.01,
                                       region=dict(lo=[0, 0, 0], hi=[0.02, 0.02, 0.03])))
    assert refdem.Simulation.from_config(lifted, progress=False).x[:, 2].min() > 0.01


def test_trim_removes_the_top_and_settles(tmp_path):
    text = CASE.format(out=tmp_path / "t") + "\n[trim]\nheight = 0.006\n"
    case = tmp_path / "case.toml"
    case.write_text(text)
    result = refdem.Simulation.from_config(case, progress=False).run()
    assert result.at_rest
    snap = sg.read(tmp_path / "t" / "final.h5")
    assert snap.n_particles < 160 and snap.x[:, 2].max() <= 0.006 + 0.0015
    assert sg.self_checks(snap)["at_rest"]


def test_trim_without_settling_logs_the_trimmed_grid(tmp_path):
    """A frame at the rest step, then the trim at that same step and no settling: the frame's
    rows and then the trimmed bed's (equal to stressgrid's grid on final.h5), both at that
    step."""
    text = CASE.format(out=tmp_path / "t").replace("every = 10000", "every = 500") + \
        "\n[trim]\nheight = 0.006\nsettle = false\n"
    case = tmp_path / "case.toml"
    case.write_text(text)
    refdem.Simulation.from_config(case, progress=False).run()
    snap = sg.read(tmp_path / "t" / "final.h5")
    assert snap.n_particles < 160
    grid = pd.read_csv(tmp_path / "t" / "grid_stress.csv")
    at = grid[grid["step"] == snap.meta["step"]]
    assert len(at) == 24 and grid["step"].max() == snap.meta["step"]
    before, last = at.iloc[:12], at.iloc[12:]
    assert before["count"].sum() > last["count"].sum()
    f = sg.grid_stress(snap, "bagi", (2, 2, 3))
    np.testing.assert_allclose(last["s_zz"].to_numpy(), f.sigma[..., 2, 2].ravel(), rtol=1e-9)


def test_cli_restart_continues_the_run(tmp_path):
    exe = Path(sys.executable).with_name("refdem")
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(out=tmp_path / "a").replace("until_rest = true",
                                                              "until_rest = false\nsteps = 3000"))
    r = subprocess.run([str(exe), "run", str(case), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    more = case.read_text().replace("steps = 3000", "steps = 5000")
    case.write_text(more)
    r = subprocess.run([str(exe), "run", str(case), "--quiet", "--restart",
                        str(tmp_path / "a" / "checkpoint.h5"), "--out", str(tmp_path / "b")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "5000 steps" in r.stdout
    # the same as 5000 steps in one go
    r = subprocess.run([str(exe), "run", str(case), "--quiet", "--out", str(tmp_path / "c")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    b, c = sg.read(tmp_path / "b" / "final.h5"), sg.read(tmp_path / "c" / "final.h5")
    np.testing.assert_array_equal(b.x, c.x)
    np.testing.assert_array_equal(b.contact_force, c.contact_force)
