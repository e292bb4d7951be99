"""The paper study's two smallest cases of Table 2 and the smallest of Table 3 end to end
(examples/paper/study.py), checked against the paper's claims: at rest, Bagi's RAI below 0.03 %
for spheres and 0.3 % for ellipsoids, Weber's above 1 %; Drescher's asymmetry is the moment of
the weight about its origin (exactly, with the frame's accelerations); Table 4's formulas on a
small bed; and every formula through a small dynamic deposition: modified Nicot symmetric in
every frame and equal to Bagi at rest, Bagi not symmetric in motion. The document and the
committed results are checked in test_paper_results.py."""

import importlib.util
import json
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
    mod.RESULTS = tmp_path_factory.mktemp("results")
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
    assert table.loc["bagi", "s_zz"] < 0


def test_drescher_asymmetry_is_the_moment_of_the_weight_about_its_origin(study):
    """Drescher - Bagi = (1/V) sum m (a - g) (x) (x - o) to round-off with the frame's
    accelerations; with o at the centre of mass its asymmetry falls to Bagi's scale."""
    rows = {r["key"]: r for r in study.origin_rows()}
    for case in ("table2-68", "table2-153", "table3-70"):
        for where in ("corner", "floor-middle", "mass-centre"):
            assert rows[f"{case}/{where}"]["identity_residual"] < 1e-12
        corner, centre = rows[f"{case}/corner"], rows[f"{case}/mass-centre"]
        assert corner["drescher_skew_pct"] > 1.0
        assert centre["drescher_skew_pct"] < 1e-3 * corner["drescher_skew_pct"]


def test_table4_formulas_on_a_small_bed(study):
    """At rest: De Saxcé and modified Nicot symmetric to round-off, Weber = Nicot, and De
    Saxcé = Nicot-2 = Bagi up to what the rest left."""
    t = {r["formula"]: r for r in study.table4_rows("table2-153")}
    assert set(t) == set(study.FORMULAS)
    assert t["desaxce"]["skew_pct"] < 1e-10 and t["nicot2"]["skew_pct"] < 1e-10
    assert t["weber"]["s_zz"] == pytest.approx(t["nicot"]["s_zz"], rel=1e-6)
    for f in ("desaxce", "nicot2", "desaxce2"):
        assert t[f]["s_zz"] == pytest.approx(t["bagi"]["s_zz"], rel=1e-3)
    assert t["weber"]["skew_pct"] > 100 * t["bagi"]["skew_pct"]


def test_every_formula_through_a_dynamic_deposition(study):
    """68 spheres dropped with a frame every 0.01 s (exact accelerations): modified Nicot is
    symmetric in every frame and equals Bagi once at rest; Bagi, Weber and Nicot are not
    symmetric while the bed moves; De Saxcé is Nicot-2 transposed."""
    text = study.table2_case(68, every=20000)
    study.run_case("dyn-68", text, quiet=True)
    rows = study.dynamic_rows("dyn-68")
    assert len(rows) >= 30
    assert max(r["nicot2_skew_pct"] for r in rows) < 1e-10
    assert max(r["desaxce_skew_pct"] for r in rows) < 1e-10
    moving = [r for r in rows if r["rms_speed"] > 0.05 and r["contacts"] > 10]
    assert moving
    for f in ("bagi", "weber", "nicot"):
        assert max(r[f"{f}_skew_pct"] for r in moving) > 1.0, f
    for r in rows:
        assert r["desaxce_sxz"] == pytest.approx(r["nicot2_szx"], rel=1e-9, abs=1e-9)
    last = rows[-1]
    assert last["rms_speed"] < 1e-3 and last["nicot2_minus_bagi"] < 1e-3


def test_a_finished_case_is_not_rerun_and_the_report_has_it(study, capsys):
    final = study.OUT / "table2-68" / "final.h5"
    before = final.stat().st_mtime_ns
    study.main(["run", "table2-68", "--quiet"])
    assert final.stat().st_mtime_ns == before
    study.main(["report"])
    out = capsys.readouterr().out
    assert "| 68 |" in out and "| 153 |" in out
    assert (study.RESULTS / "realisations.csv").exists()
    assert set(json.loads((study.RESULTS / "provenance.json").read_text())["cases"]) >= {
        "table2-68", "table2-153", "table3-70"}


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


def test_tables_6_and_7_on_a_small_mpi_run(study):
    """Table 6's case made small (600 soft spheres, 0.5 s) on 2 MPI ranks: the 3 x 3 x 4 grid
    refdem computed while running equals stressgrid's on the final state, every cell is symmetric
    and compressed; Table 7's sweep adds up to the whole bed in every grid, and its one-cell grid
    is the whole bed's stress."""
    text = study.cases()[study.TABLE6_CASE]
    for old, new in (("count = 7200", "count = 600"), ("youngs_modulus = 4.5e10",
                                                       "youngs_modulus = 1e7"),
                     ("dt = 5e-7", "dt = 1e-5"), ("max_time = 2.0 ", "max_time = 0.5 "),
                     ("0.054, 0.054, 0.2", "0.027, 0.027, 0.06")):
        assert old in text
        text = text.replace(old, new)
    study.MPI_RANKS["mini-7200"] = 2
    study.run_case("mini-7200", text, quiet=True)
    assert study.info_of("mini-7200")["ranks"] == "2"
    rows = study.table6_rows("mini-7200")
    assert len(rows) == 36 and sum(r["particles"] for r in rows) >= 600
    assert {r["column"] for r in rows} == {"central", "edge", ""}
    for r in rows:
        assert r["post_diff"] < 1e-9
        assert r["skew_pct"] < 1e-2                          # nearly at rest: symmetric
        assert r["s_zz"] < 0.0 or r["particles"] == 0
    t = study.table7_rows("mini-7200")
    assert [r["shape"] for r in t] == ["x".join(map(str, s)) for s in
                                       study.SWEEP_7K + study.SWEEP_FINE]
    assert max(r["whole_region_check"] for r in t) < 1e-9
    assert max(r["skew_pct"] for r in t) < 0.1      # cells of a few spheres, not quite at rest
    whole = sg.stress(sg.read(study.OUT / "mini-7200" / "final.h5"), "bagi")
    assert t[0]["s_zz"] == pytest.approx(whole[2, 2], rel=1e-12)
    assert t[0]["count"] >= 600
