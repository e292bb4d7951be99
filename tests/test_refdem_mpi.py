"""refdem under real MPI (mpiexec from the venv): the trajectory does not depend on the number of
ranks, the patch test, restart with another rank count, in-run stress through partial sums, and
a failing rank ending every rank."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg

MPIEXEC = Path(sys.executable).with_name("mpiexec")
pytestmark = [pytest.mark.mpi,
              pytest.mark.skipif(not MPIEXEC.exists(), reason="mpich (optional extra) missing")]

# a dense, agitated start: a lattice at solid fraction ~0.3-0.5 in a closed box, 0.5 m/s each
AGITATED = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
damping_ratio = 0.3

[particles]
count = 400
radius = [0.0008, 0.0012]
seed = 5
placement = "lattice"
region = {{ lo = [0.0, 0.0, 0.0], hi = [0.024, 0.018, 0.018] }}
initial_speed = 0.5

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.024, 0.018, 0.018]
walls = ["x-", "x+", "y-", "y+", "z-", "z+"]

[run]
dt = 2e-5
steps = {steps}
check_every = 500

[output]
every = {every}
checkpoint_every = {checkpoint}

[grid]
shape = [3, 2, 2]
formula = "bagi"
kernel = "lucy"
width = 0.004

[parallel]
rebalance_every = 500
{blocks}
"""

# the paper's patch test: 162 spheres in two layers, four fixed blocks, moving across them
PATCH = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.4
damping_ratio = 0.2

[particles]
count = 162
radius = 0.001
seed = 3
placement = "lattice"
region = { lo = [0.0, 0.0, 0.0], hi = [0.01845, 0.01845, 0.0042] }
initial_speed = 0.4

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.01845, 0.01845, 0.012]
walls = ["x-", "x+", "y-", "y+", "z-", "z+"]

[run]
dt = 2e-5
steps = 4000
gravity = [0.0, 0.0, -9.81]

[output]
every = 50

[parallel]
adaptive = false
"""


def run(ranks, case, out, *extra, check=True, timeout=300):
    cmd = [sys.executable, "-m", "refdem", "run", str(case), "--out", str(out), "--quiet",
           *extra]
    if ranks > 1:
        cmd = [str(MPIEXEC), "-n", str(ranks), sys.executable, "-m", "mpi4py"] + cmd[1:]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if check:
        assert r.returncode == 0, r.stderr[-3000:]
    return r


def info(out):
    rows = (line.split(maxsplit=1) for line in (out / "run.txt").read_text().splitlines())
    return {k: v for k, v in rows}


def write_case(path, text, **kw):
    path.write_text(text.format(**kw) if kw else text)
    return path


@pytest.fixture(scope="module")
def agitated(tmp_path_factory):
    d = tmp_path_factory.mktemp("agitated")
    case = write_case(d / "case.toml", AGITATED, steps=5000, every=5000, checkpoint=0,
                      blocks="")
    runs = {}
    for p in (1, 2, 3, 4):
        runs[p] = d / f"p{p}"
        run(p, case, runs[p])
    return d, runs


def test_trajectory_is_bitwise_independent_of_the_rank_count(agitated):
    _, runs = agitated
    ref = sg.read(runs[1] / "final.h5")
    assert info(runs[1])["migrated"] == "0"
    for p in (2, 3, 4):
        got = sg.read(runs[p] / "final.h5")
        meta = info(runs[p])
        assert int(meta["migrated"]) > 50, meta                 # particles changed owner
        assert int(meta["cross_block_contact_steps"]) > 1000, meta   # pairs spanned blocks
        np.testing.assert_array_equal(got.ids, ref.ids)
        np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
        np.testing.assert_array_equal(got.v, ref.v)
        np.testing.assert_array_equal(got.w, ref.w)
        assert got.n_contacts == ref.n_contacts
    # the run really moved: far from the start
    assert float(info(runs[1])["rms_speed"]) > 1e-3


def test_in_run_stress_equals_stressgrid_on_the_gathered_snapshot(agitated):
    _, runs = agitated
    for p in (1, 4):
        snap = sg.read(runs[p] / "final.h5")
        expect = sg.grid_stress(snap, "bagi", (3, 2, 2))      # bounds: the particles' extent
        got = pd.read_csv(runs[p] / "grid_stress.csv")
        got = got[got["step"] == 5000]
        ref = expect.to_frame()
        assert len(got) == len(ref) == 12
        for c in ("s_xx", "s_yy", "s_zz", "s_xy", "s_yx", "s_xz", "s_zx", "count"):
            scale = np.abs(ref[c]).max()
            np.testing.assert_allclose(got[c].to_numpy(), ref[c].to_numpy(), rtol=1e-9,
                                       atol=1e-12 * scale)
        assert (runs[p] / "grid_stress.vti").exists()
        # coarse-graining in the run: each rank's half of its cross-block contacts
        cg = sg.coarse_grain(snap, "lucy", 0.004, mesh=(3, 2, 2), bounds=snap.extent())
        got = pd.read_csv(runs[p] / "cg.csv")
        got = got[got["step"] == 5000]
        ref = cg.profile()
        for c in ("density", "sxx", "szz", "sxz", "szx", "cyy", "coordination"):
            scale = np.abs(ref[c]).max()
            assert scale > 0
            np.testing.assert_allclose(got[c].to_numpy(), ref[c].to_numpy(), rtol=1e-9,
                                       atol=1e-12 * scale)
        assert (runs[p] / "cg.vti").exists()


def test_restart_with_another_rank_count_equals_the_uninterrupted_run(agitated, tmp_path):
    d, runs = agitated
    half = write_case(tmp_path / "half.toml", AGITATED, steps=2500, every=0, checkpoint=1000,
                      blocks="")
    run(2, half, tmp_path / "first")
    whole = d / "case.toml"
    run(3, whole, tmp_path / "second", "--restart", str(tmp_path / "first" / "checkpoint.h5"))
    ref = sg.read(runs[1] / "final.h5")
    got = sg.read(tmp_path / "second" / "final.h5")
    assert got.meta["step"] == ref.meta["step"] == 5000
    np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
    np.testing.assert_array_equal(got.w, ref.w)


def test_eight_blocks_meeting_at_a_vertex(tmp_path):
    """2 x 2 x 2 blocks: ghosts through faces, edges and the vertex where all eight meet."""
    case = write_case(tmp_path / "case.toml", AGITATED, steps=1500, every=0, checkpoint=0,
                      blocks="blocks = [2, 2, 2]")
    run(1, case, tmp_path / "one")
    run(8, case, tmp_path / "eight", timeout=600)
    a = sg.read(tmp_path / "one" / "final.h5")
    b = sg.read(tmp_path / "eight" / "final.h5")
    assert int(info(tmp_path / "eight")["migrated"]) > 0
    np.testing.assert_array_equal(np.c_[a.x], np.c_[b.x])


def test_patch_test_of_the_paper(tmp_path):
    case = write_case(tmp_path / "patch.toml", PATCH)
    run(1, case, tmp_path / "serial")
    run(4, case, tmp_path / "blocks", "--force")
    a = sg.read(tmp_path / "serial" / "final.h5")
    b = sg.read(tmp_path / "blocks" / "final.h5")
    assert a.n_particles == 162
    np.testing.assert_array_equal(np.c_[a.x], np.c_[b.x])
    np.testing.assert_array_equal(a.w, b.w)
    meta = info(tmp_path / "blocks")
    assert meta["blocks"] == "2 2 1" and int(meta["migrated"]) > 0
    # with fixed blocks halving the container in x and y: particles crossed block faces (their
    # block changes between frames) and contacts joined diagonal blocks, which only see each
    # other through the edge where all four blocks meet
    mid = 0.01845 / 2
    blocks, diagonal = [], 0
    with sg.open(tmp_path / "blocks" / "frames.h5") as frames:
        for snap in frames:
            b = (snap.x[:, 0] >= mid).astype(int) + 2 * (snap.x[:, 1] >= mid)
            blocks.append(b)
            bi, bj = b[snap.contact_i], b[snap.contact_j]
            diagonal += int(np.count_nonzero(bi + bj == 3))      # blocks 0-3 or 1-2
    blocks = np.array(blocks)
    assert (blocks[1:] != blocks[:-1]).sum() > 10
    assert diagonal > 0


def test_a_failing_rank_ends_every_rank_with_one_message(tmp_path):
    # no side walls: particles fly out of the domain within milliseconds
    text = AGITATED.format(steps=20000, every=0, checkpoint=0, blocks="").replace(
        'walls = ["x-", "x+", "y-", "y+", "z-", "z+"]', 'walls = ["z-"]').replace(
        "initial_speed = 0.5", "initial_speed = 3.0")
    case = write_case(tmp_path / "case.toml", text)
    r = run(2, case, tmp_path / "out", check=False, timeout=120)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("refdem: error:")]
    assert len(lines) == 1, r.stderr[-2000:]
    assert "left the domain" in lines[0] and "rank" in lines[0] and "step" in lines[0]
    assert "particle" in lines[0] and "last good state" in lines[0]
    assert sg.read(tmp_path / "out" / "final.h5").n_particles == 400


def test_block_boundaries_follow_the_particles(tmp_path):
    text = AGITATED.format(steps=1000, every=500, checkpoint=0, blocks="")
    text = text.replace("[output]\n", "[output]\nblocks = true\n")
    case = write_case(tmp_path / "case.toml", text)
    run(2, case, tmp_path / "out")
    import pyvista as pv

    files = sorted((tmp_path / "out" / "blocks").glob("blocks_*.vtu"))
    assert len(files) == 2
    mesh = pv.read(files[-1])
    assert mesh.n_cells == 2
    assert mesh.cell_data["particles"].sum() == 400
    # the two blocks meet on one plane x = cut, inside the particles' extent
    b0, b1 = (mesh.extract_cells(k).bounds for k in range(2))
    assert b0[1] == pytest.approx(b1[0])


def test_two_rank_trajectory_equals_its_pin(agitated):
    """The 2-rank run of the agitated case ends in the pinned state (test_trajectory_pins.py;
    the pin was recorded from this run before refdem's redesign)."""
    from test_trajectory_pins import checksum, pinned

    _, runs = agitated
    # on a CPU model other than the pins': the 1-rank run of this machine
    pin = pinned("agitated_2_ranks") or checksum(sg.read(runs[1] / "final.h5"))
    assert checksum(sg.read(runs[2] / "final.h5")) == pin


def test_moving_and_servo_walls_under_mpi(tmp_path):
    """A prescribed wall moves identically on 1 and 2 ranks; a servo wall, whose stress is a sum
    over the ranks' contacts (added in another order), follows the same path to rounding."""
    import tomllib

    peer = Path(__file__).resolve().parent / "data" / "liggghts_peer"
    case = (peer / "case.toml").read_text()
    case = case.replace('count = 300\nradius = 0.0015\nseed = 3\nplacement = "lattice"\n'
                        'region = { lo = [0.0, 0.0, 0.0], hi = [0.015, 0.015, 0.06] }',
                        f'from = "{peer / "peer.atoms.dump"}"\nformat = "liggghts"')
    case = case.replace('hi = [0.015, 0.015, 0.06]\nwalls = ["x-", "x+", "y-", "y+", "z-"]',
                        'hi = [0.015, 0.015, 0.0422]\nwalls = ["x-", "x+", "y-", "y+", "z-", '
                        '"z+"]')
    case = case.replace("until_rest = true", "steps = 12000").replace("max_time = 1.0\n", "")
    case += ('\n[walls."z+"]\nstress = 2000.0\nmax_speed = 0.05\n'
             '\n[walls."x-"]\nvelocity = [[0.0, 0.0], [0.02, 0.005]]\n')
    assert "from =" in case and '[walls."z+"]' in case
    tomllib.loads(case)
    path = write_case(tmp_path / "case.toml", case)
    logs = {}
    for p in (1, 2):
        run(p, path, tmp_path / f"p{p}")
        logs[p] = pd.read_csv(tmp_path / f"p{p}" / "walls.csv")
    one, two = (logs[p].set_index(["step", "wall"]) for p in (1, 2))
    assert one.index.equals(two.index)
    x_minus = one.xs("x-", level="wall")
    assert (x_minus.position.diff().dropna() > 0).all()            # it moved in, along +x
    np.testing.assert_array_equal(x_minus.position, two.xs("x-", level="wall").position)
    lid1, lid2 = one.xs("z+", level="wall"), two.xs("z+", level="wall")
    assert lid1.position.iloc[-1] < lid1.position.iloc[0]          # the servo closed the lid
    np.testing.assert_allclose(lid2.position, lid1.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lid2.stress, lid1.stress, rtol=1e-3, atol=1.0)


PERIODIC = AGITATED.format(steps=2000, every=0, checkpoint=0, blocks="").replace(
    'walls = ["x-", "x+", "y-", "y+", "z-", "z+"]',
    'periodic = "xy"\nwalls = ["z-", "z+"]').replace(
    'formula = "bagi"', 'formula = "bagi"\nbounds = "container"').replace(
    'damping_ratio = 0.3', 'damping_ratio = 0.3\nrolling_resistance = 0.1')


def test_periodic_cells_are_bitwise_independent_of_the_rank_count(tmp_path):
    """Periodic along x and y, with rolling resistance (its springs migrate with their
    particles): on 2 ranks a block's two x-neighbours are one rank (two image codes), on 3 the
    ends of the row meet across the face; the same trajectory as on 1 rank, and the in-run
    stress equals stressgrid's on the gathered (periodic) snapshot."""
    case = write_case(tmp_path / "case.toml", PERIODIC)
    assert 'periodic = "xy"' in PERIODIC and "rolling_resistance = 0.1" in PERIODIC
    ref = None
    for p in (1, 2, 3):
        run(p, case, tmp_path / f"p{p}")
        snap = sg.read(tmp_path / f"p{p}" / "final.h5")
        assert snap.meta["periodic"] == (True, True, False)
        if ref is None:
            ref = snap
            continue
        assert int(info(tmp_path / f"p{p}")["migrated"]) > 50
        np.testing.assert_array_equal(snap.ids, ref.ids)
        np.testing.assert_array_equal(np.c_[snap.x], np.c_[ref.x])
        np.testing.assert_array_equal(snap.v, ref.v)
        np.testing.assert_array_equal(snap.w, ref.w)
        assert snap.n_contacts == ref.n_contacts
    # contacts across the periodic faces: branch vectors longer than half the box by plain
    # differences
    d = np.abs(ref.x[ref.contact_j] - ref.x[ref.contact_i])
    assert (d[:, 0] > 0.012).sum() + (d[:, 1] > 0.009).sum() > 5
    expect = sg.grid_stress(ref, "bagi", (3, 2, 2), bounds=ref.meta["domain"]).to_frame()
    _columns_match(tmp_path / "p3" / "grid_stress.csv", 2000, expect,
                   ("s_xx", "s_zz", "s_xz", "s_zx", "count"))
    # coarse-graining in the run wraps its kernel across the periodic faces
    expect = sg.coarse_grain(ref, "lucy", 0.004, mesh=(3, 2, 2)).profile()
    _columns_match(tmp_path / "p3" / "cg.csv", 2000, expect,
                   ("density", "sxx", "szz", "sxz", "coordination"))


def _columns_match(table, step, expect, columns):
    """The rows of ``table`` (a run's CSV) at ``step`` equal ``expect``'s in ``columns``."""
    got = pd.read_csv(table)
    got = got[got["step"] == step]
    for c in columns:
        scale = np.abs(expect[c]).max()
        np.testing.assert_allclose(got[c].to_numpy(), expect[c].to_numpy(), rtol=1e-9,
                                   atol=1e-12 * scale)


def test_the_automatic_layout_does_not_cut_the_gravity_axis():
    from refdem.parallel import auto_blocks

    tall = (0.09, 0.09, 0.15)                       # least surface alone would cut z
    assert auto_blocks(2, tall) == (1, 1, 2)
    assert auto_blocks(2, tall, gravity=(0, 0, -9.81)) in ((2, 1, 1), (1, 2, 1))
    assert auto_blocks(4, tall, gravity=(0, 0, -9.81)) == (2, 2, 1)
    assert auto_blocks(2, tall, gravity=(-9.81, 0, 0))[0] == 1   # gravity along x: x not cut
    assert auto_blocks(2, tall, gravity=(0, 0, 0)) == (1, 1, 2)  # no gravity: least surface


def test_balanced_cuts_split_a_lattice_plane_and_follow_the_weights():
    """Count-balanced cuts (``[parallel] balance = "count"``, and ``rebalance_every``) leave
    equal sums of the particles' work between them, to a few particles, even where a whole
    lattice plane sits at one x (within micrometres)."""
    from refdem import parallel as par

    d = par.Domain(par.world(), None, (0, 0, 0), (0.09, 0.09, 0.15), 0.0033, balance="count")
    assert d.balance == "count"
    rng = np.random.default_rng(1)
    planes = 0.00153 + 0.00306 * np.arange(29)                 # bench/deposit_20k.toml's
    xa = np.repeat(planes, 690) + rng.uniform(-7.5e-6, 7.5e-6, 29 * 690)
    n = len(xa)
    ones = np.ones(n)
    (cut,) = d._median_cuts(xa, 0.0, 0.09, 2, ones)
    assert abs(planes[14] - cut) < 7.5e-6                      # inside the middle plane
    assert abs(int((xa < cut).sum()) - n / 2) <= 3
    # "extent" cuts the middle of the particles' extent: once they touch both walls (0.09 m
    # apart) that is 0.045 m, and the whole middle plane (0.04437 m) is on one side
    assert abs(int((xa < 0.045).sum()) - n / 2) > 300
    cuts = d._median_cuts(xa, 0.0, 0.09, 3, ones)
    counts = np.histogram(xa, [-1.0, *cuts, 1.0])[0]
    assert np.abs(np.cumsum(counts)[:2] - n * np.arange(1, 3) / 3).max() <= 3
    # heavier particles on the left (more contacts): the cut moves left, the sums match
    w = np.where(xa < 0.03, 3.0, 1.0)
    (cut,) = d._median_cuts(xa, 0.0, 0.09, 2, w)
    assert cut < planes[14] - 0.003
    assert abs(w[xa < cut].sum() - w.sum() / 2) <= 3.0


@pytest.mark.parametrize("value", ["even", 1, True])
def test_a_bad_balance_names_the_key(value):
    import tomllib

    import refdem

    case = tomllib.loads(AGITATED.format(steps=10, every=0, checkpoint=0, blocks=""))
    case["parallel"]["balance"] = value
    with pytest.raises(refdem.ConfigError, match=r"parallel\.balance"):
        refdem.config.from_dict(case)
