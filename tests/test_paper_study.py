"""The paper study's two smallest cases of Table 2 and the smallest of Table 3 end to end
(examples/paper/study.py), checked against the paper's claims: at rest, Bagi's RAI below 0.03 %
for spheres and 0.3 % for ellipsoids, Weber's above 1 %. Drescher's is far above both; the
paper's "near 95 %" is measured on its 1,536 bed, and on these narrow sphere columns (origin at
the container's corner) it is 60-70 % (docs/reproduction.md)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg

pytestmark = pytest.mark.slow  # more than about 5 s (make test-fast leaves it out)

STUDY = Path(__file__).resolve().parents[1] / "examples" / "paper" / "study.py"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("paper_study", STUDY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.OUT = tmp_path_factory.mktemp("paper")
    mod.main(["run", "table2-68", "table2-153", "table3-70", "--quiet"])
    return mod


@pytest.mark.parametrize("n", [68, 153])
def test_smallest_table2_beds_meet_the_papers_claims(study, n):
    name = f"table2-{n}"
    assert study.status(name) == "at rest"
    snap = sg.read(study.OUT / name / "final.h5")
    assert snap.n_particles == n
    table = sg.compare(snap)
    assert table.loc["bagi", "rai"] < 3e-4                  # below 0.03 %
    assert table.loc["weber", "rai"] > 1e-2                 # above 1 %
    assert table.loc["drescher", "rai"] > 0.5               # strongly asymmetric (origin 0)
    assert table.loc["drescher", "rai"] > table.loc["weber", "rai"]
    assert table.loc["bagi", "s_zz"] < 0


def test_a_finished_case_is_not_rerun_and_the_report_has_it(study, capsys):
    final = study.OUT / "table2-68" / "final.h5"
    before = final.stat().st_mtime_ns
    study.main(["run", "table2-68", "--quiet"])
    assert final.stat().st_mtime_ns == before
    study.main(["report"])
    out = capsys.readouterr().out
    assert "| 68 |" in out and "| 153 |" in out
    assert (study.OUT / "table2.csv").exists()


def test_smallest_table3_bed_meets_the_papers_claims(study):
    """70 polydisperse ellipsoids (1:0.8:0.6, a = 1.0-2.5 mm, the reduced stiffness)."""
    assert study.status("table3-70") == "at rest"
    snap = sg.read(study.OUT / "table3-70" / "final.h5")
    assert snap.n_particles == 70 and snap.rot is not None
    assert snap.semi[:, 0].min() >= 0.001 and snap.semi[:, 0].max() <= 0.0025
    table = sg.compare(snap, formulas=["weber", "bagi", "drescher"])
    assert table.loc["bagi", "rai"] < 3e-3                  # below 0.3 %
    assert table.loc["weber", "rai"] > 1e-2
    assert table.loc["drescher", "rai"] > 0.5


def test_the_side_walls_share_is_what_the_floor_does_not_carry(study):
    """The section-9 Janssen measure on a bed at rest: the floor and the side walls together
    carry the weight, so the side walls' share is the weight the floor does not carry. Its sign
    is not asserted: wall friction holds whatever the deposition left, and on this narrow column
    (three spheres wide) a last-bit change in the arithmetic can leave the walls pushing down
    (docs/reproduction.md)."""
    snap = sg.read(study.OUT / "table2-153" / "final.h5")
    side = study.wall_share(snap)
    floor = np.array([label == "z-" for label in snap.wall_label.tolist()])
    weight = snap.mass.sum() * 9.81
    assert side + snap.wall_force[floor, 2].sum() / weight == pytest.approx(1.0, abs=1e-3)
    assert snap.wall_force[floor, 2].sum() > 0.0 and side != 0.0


def test_a_capped_case_continues_when_its_cap_is_raised(study):
    """The study's resume: a case stopped at its time cap continues from its checkpoint once its
    max_time is raised, keeps the earlier files, sums the wall times, and ends where a run
    straight to the new cap ends, bitwise."""
    short = study.cases()["table2-68"].replace("max_time = 2.0", "max_time = 0.05")
    long = short.replace("max_time = 0.05", "max_time = 0.08")
    study.run_case("resume-68", short, quiet=True)
    assert study.status("resume-68") == "ran, not at rest"
    wall_first = study.run_times("resume-68")[1]
    study.run_case("resume-68", short, quiet=True)             # the same cap: skipped
    assert study.info_of("resume-68")["steps"] == "100000"
    study.run_case("resume-68", long, quiet=True)
    d = study.OUT / "resume-68"
    assert (d / "run.before_restart.txt").exists() and (d / "energy.before_restart.csv").exists()
    assert study.run_times("resume-68")[1] > wall_first
    study.run_case("straight-68", long, quiet=True)
    a = sg.read(d / "final.h5")
    b = sg.read(study.OUT / "straight-68" / "final.h5")
    assert study.info_of("resume-68")["steps"] == study.info_of("straight-68")["steps"]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
