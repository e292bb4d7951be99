"""The YADE reader on real YADE 2023.02a output (tests/data/yade: a settled bed in a box of five
box bodies, and a periodic packing), against YADE's own per-body forces (O.forces.f) and its
Love-Weber stress (utils.getStress), the reader contract, and a corpus of malformed files."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from stressgrid.kinematics import contact_sums
from stressgrid.measures import asymmetry, rai
from reader_contract import check_reader

D = Path(__file__).resolve().parent / "data" / "yade"
BED_P, BED_I, BED_W = D / "bed_particles.txt", D / "bed_interactions.txt", D / "bed_walls.txt"
PER_P, PER_I = D / "peri_particles.txt", D / "peri_interactions.txt"
BED_J = json.loads((D / "bed_stress.json").read_text())
PER_J = json.loads((D / "peri_stress.json").read_text())
CELL = np.diag(PER_J["hSize"])
NO_G = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def bed():
    return sg.read(BED_P, contacts=BED_I, walls=BED_W)


@pytest.fixture(scope="module")
def peri():
    return sg.read(PER_P, contacts=PER_I, cell=CELL, gravity=NO_G)


def _yade_columns(path):
    """The file's own columns, read independently of the reader (textExt header names)."""
    names = path.read_text().splitlines()[1][1:].split()
    arr = np.loadtxt(path, comments="#")
    return {n: arr[:, k] for k, n in enumerate(names)}


def test_registered_and_sniffed(bed):
    assert "yade" in sg.formats()
    with sg.open(BED_P, contacts=BED_I, walls=BED_W) as frames:     # no format=: sniffed
        assert type(frames).format_name == "yade" and len(frames) == 1
    assert bed.n_particles == 150 == BED_J["n_spheres"]
    assert bed.n_contacts + bed.n_wall_contacts == BED_J["n_real_interactions"]
    assert bed.n_wall_contacts == BED_J["n_wall_interactions"] == 76
    assert bed.ids.min() == 5                      # the five walls are bodies 0-4
    assert set(bed.wall_label) <= {"floor", "xlo", "xhi", "ylo", "yhi"}
    assert bed.meta["walls"] and bed.meta["source"]["format"] == "yade"
    assert bed.meta["source"]["ignored_columns"] == ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]
    np.testing.assert_array_equal(bed.gravity, BED_J["gravity"])


def test_reader_contract(tmp_path):
    check_reader(BED_P, tmp_path, n_frames=1, format="yade", contacts=BED_I, walls=BED_W)
    check_reader(PER_P, tmp_path, n_frames=1, format="yade", contacts=PER_I, cell=CELL,
                 gravity=NO_G)


def test_forces_equal_yade_body_forces(bed):
    """The reader's contact and wall forces, summed per particle, are YADE's O.forces.f (the
    Fx Fy Fz attrs) and balance the weight: Fn+Fs acts on id2, -(Fn+Fs) on id1."""
    col = _yade_columns(BED_P)
    rows = bed.rows_of(col["id"].astype(np.int64), "t", "id")
    yade_f = np.zeros((bed.n_particles, 3))
    yade_f[rows] = np.column_stack([col["Fx"], col["Fy"], col["Fz"]])
    F, tau, count = contact_sums(bed)
    weight = bed.mass * 9.81
    assert (np.linalg.norm(F - yade_f, axis=1) / weight).max() < 1e-5      # %g: 6 digits
    residual = np.linalg.norm(F + bed.mass[:, None] * bed.gravity, axis=1) / weight
    assert residual.max() < 1e-5
    assert count.min() >= 1
    checks = sg.self_checks(bed)
    assert checks["at_rest"] and checks["separated_pairs"] == 0
    assert checks["max_unbalanced"] < 1e-5
    # torques: (c - x_p) x f summed per particle is YADE's O.forces.t, up to the %g rounding of
    # x_p (5e-8 m) times the weight
    yade_t = np.zeros((bed.n_particles, 3))
    yade_t[rows] = np.column_stack([col["Tx"], col["Ty"], col["Tz"]])
    assert (np.linalg.norm(tau - yade_t, axis=1) / (weight * bed.semi[:, 0])).max() < 1e-4
    # the opposite convention is off by two weights
    flipped = sg.Snapshot(
        {"id": bed.ids, "x": bed.x[:, 0], "y": bed.x[:, 1], "z": bed.x[:, 2],
         "radius": bed.semi[:, 0], "mass": bed.mass},
        {"i": bed.ids[bed.contact_i], "j": bed.ids[bed.contact_j], "cx": bed.contact_point[:, 0],
         "cy": bed.contact_point[:, 1], "cz": bed.contact_point[:, 2], "fx": -bed.contact_force[:, 0],
         "fy": -bed.contact_force[:, 1], "fz": -bed.contact_force[:, 2]},
        {"i": bed.ids[bed.wall_i], "wall": bed.wall_label, "cx": bed.wall_point[:, 0],
         "cy": bed.wall_point[:, 1], "cz": bed.wall_point[:, 2], "fx": -bed.wall_force[:, 0],
         "fy": -bed.wall_force[:, 1], "fz": -bed.wall_force[:, 2]})
    assert sg.self_checks(flipped)["max_unbalanced"] > 1.9


def test_wall_forces_carry_the_weight(bed):
    up = bed.wall_force[:, 2].sum()
    assert up == pytest.approx(bed.mass.sum() * 9.81, rel=1e-5)
    assert np.all(bed.wall_force[bed.wall_label == "floor", 2] > 0)   # the floor pushes up
    assert np.all(bed.wall_force[bed.wall_label == "xlo", 0] > 0)     # xlo pushes towards +x
    assert np.all(bed.wall_force[bed.wall_label == "xhi", 0] < 0)


def test_weber_equals_yade_getstress(bed):
    """utils.getStress(V) = (1/V) sum (Fn+Fs)(x1-x2)^T: force index first, tension positive,
    SPEC's Weber. Evaluated by YADE after erasing the sphere-wall interactions."""
    V = BED_J["volume"]
    ours = sg.stress(bed, "weber", volume=V)
    yade = np.array(BED_J["getStress_sphere_sphere_only"])
    np.testing.assert_allclose(ours, yade, rtol=0, atol=1e-5 * np.abs(yade).max())
    assert np.all(np.diag(ours) < 0)                               # compression negative
    # with every interaction, YADE's branch of a wall interaction runs to the box centre
    # (x1 = wall, id2 = sphere): + sum f_wall->p (x_wall - x_p)^T
    centre = {k: np.array(v) for k, v in BED_J["wall_centres"].items()}
    xw = np.array([centre[str(w)] for w in bed.wall_label])
    extra = np.einsum("ki,kj->ij", bed.wall_force, xw - bed.x[bed.wall_i]) / V
    yade_all = np.array(BED_J["getStress_all_interactions"])
    np.testing.assert_allclose(ours + extra, yade_all, rtol=0, atol=1e-5 * np.abs(yade_all).max())


def test_bagi_symmetric_at_rest(bed):
    bagi = sg.stress(bed, "bagi")
    assert asymmetry(bagi) < 1e-5
    assert rai(bagi) < 1e-4
    # at rest the rest-state identities hold on real data too
    np.testing.assert_allclose(sg.stress(bed, "nicot2"), bagi, atol=1e-6 * np.abs(bagi).max())


def test_periodic_cell_and_celldist(peri):
    assert PER_J["n_positions_outside_cell"] > 0 and PER_J["n_nonzero_cellDist"] > 0
    assert peri.meta["periodic"] == (True, True, True)
    assert np.all(peri.x >= 0) and np.all(peri.x < CELL)                 # wrapped
    assert peri.n_contacts == PER_J["n_real_interactions"] and peri.n_wall_contacts == 0
    # contact points sit next to particle i (the image of j is reached by the minimum image)
    d = np.linalg.norm(peri.contact_point - peri.x[peri.contact_i], axis=1) / peri.semi[peri.contact_i, 0]
    assert d.max() < 1.0 + 1e-3
    box = (np.zeros(3), CELL)
    ours = sg.stress(peri, "weber", region=box, volume=PER_J["volume"])
    yade = np.array(PER_J["getStress"])
    np.testing.assert_allclose(ours, yade, rtol=0, atol=1e-9 * np.abs(yade).max())
    # a wrong cell is caught through cellDist
    with pytest.raises(sg.ReadError, match=r"peri_interactions.txt, line \d+: the branch "
                                           r"x2 \+ L\*cellDist - x1"):
        sg.read(PER_P, contacts=PER_I, cell=CELL * 1.1, gravity=NO_G)


def test_wall_options_agree(bed):
    ids = sorted(BED_J["wall_ids"].values())
    for walls in (True, ids, {i: f"w{i}" for i in ids}):
        s = sg.read(BED_P, format="yade", contacts=BED_I, walls=walls)
        np.testing.assert_array_equal(s.wall_force, bed.wall_force)
        np.testing.assert_array_equal(s.ids[s.wall_i], bed.ids[bed.wall_i])
        np.testing.assert_array_equal(s.contact_force, bed.contact_force)
    by_id = sg.read(BED_P, contacts=BED_I, walls=True).wall_label      # labels are body ids
    assert [BED_J["wall_ids"][n] for n in bed.wall_label] == list(by_id)


def test_sphere_listed_as_wall_leaves_the_particles(bed):
    k = int(bed.ids[bed.contact_i[0]])
    walls = {**{v: n for n, v in BED_J["wall_ids"].items()}, k: "fixed_sphere"}
    s = sg.read(BED_P, contacts=BED_I, walls=walls)
    assert s.n_particles == bed.n_particles - 1 and k not in s.ids
    touching = np.sum((bed.ids[bed.contact_i] == k) | (bed.ids[bed.contact_j] == k))
    assert s.n_contacts == bed.n_contacts - touching
    assert np.sum(s.wall_label == "fixed_sphere") == touching
    assert s.meta["source"]["wall_spheres"] == [k]


def test_positional_columns_and_rebuilt_contact_points(tmp_path, bed):
    lines = BED_I.read_text().splitlines()
    rows = [line.split() for line in lines[1:]]
    p18 = tmp_path / "i18.txt"
    p18.write_text("\n".join(" ".join(r) for r in rows) + "\n")
    p15 = tmp_path / "i15.txt"
    p15.write_text("\n".join(" ".join(r[:15]) for r in rows) + "\n")
    for p in (p18, p15):
        s = sg.read(BED_P, format="yade", contacts=p, walls=BED_W)
        np.testing.assert_array_equal(s.contact_force, bed.contact_force)
        np.testing.assert_array_equal(s.contact_point, bed.contact_point)
    # without the contact point: rebuilt from normal and penetrationDepth (ScGeom's point)
    names = lines[0][1:].split()
    keep = [k for k, n in enumerate(names) if n not in ("cpx", "cpy", "cpz")]
    pnc = tmp_path / "nocp.txt"
    pnc.write_text("# " + " ".join(names[k] for k in keep) + "\n" +
                   "\n".join(" ".join(r[k] for k in keep) for r in rows) + "\n")
    s = sg.read(BED_P, format="yade", contacts=pnc, walls=BED_W)
    assert "rebuilt" in s.meta["source"]["contact_points"]
    np.testing.assert_allclose(s.contact_point, bed.contact_point, rtol=0, atol=2e-7)     # %g positions
    np.testing.assert_allclose(s.wall_point, bed.wall_point, rtol=0, atol=2e-7)


def test_id_x_y_z_r_matid_with_density(tmp_path, bed):
    col = _yade_columns(BED_P)
    p = tmp_path / "m.txt"
    body = "\n".join("%d\t%g\t%g\t%g\t%g\t%d" % (i, x, y, z, r, 0) for i, x, y, z, r in zip(
        col["id"], col["x"], col["y"], col["z"], col["r"]))
    p.write_text("#format id_x_y_z_r_matId\n" + body + "\n")
    with pytest.raises(sg.ReadError, match=r"m.txt, line 1: has no 'mass' or 'density' column"):
        sg.read(p, contacts=BED_I, walls=BED_W)
    for density in (2650.0, {0: 2650.0}):
        s = sg.read(p, contacts=BED_I, walls=BED_W, density=density)
        np.testing.assert_allclose(s.mass, bed.mass, rtol=2e-5)


# ---------------------------------------------------------------- malformed corpus
def _write(tmp_path, particles=None, inter=None, walls=None):
    P = BED_P.read_text().splitlines()
    Li = BED_I.read_text().splitlines()
    Wl = BED_W.read_text().splitlines()
    P, Li, Wl = (fn(x) if fn else x for fn, x in ((particles, P), (inter, Li), (walls, Wl)))
    out = []
    for name, lines in (("bed_particles.txt", P), ("bed_interactions.txt", Li),
                        ("bed_walls.txt", Wl)):
        (tmp_path / name).write_text("\n".join(lines) + "\n" if lines else "")
        out.append(tmp_path / name)
    return out


def _set(lines, k, col, value, sep="\t"):
    fields = lines[k].split()
    fields[col] = value
    lines[k] = sep.join(fields)
    return lines


FIRST_I = BED_I.read_text().splitlines()[1].split()

MALFORMED = [
    # (id, particle mutation, interaction mutation, walls mutation, one-line message)
    ("no-format-line", lambda L: L[1:], None, None,
     r"bed_particles.txt, line 1: does not start with '#format <name>' \(found '# x y z r id "
     r"vx.*'\) \(expected a file written by yade.export.textExt\)"),
    ("export-text-no-ids", lambda L: ["#format x_y_z_r"] + ["\t".join(r.split()[:4])
                                                             for r in L[2:]], None, None,
     r"bed_particles.txt, line 1: textExt format 'x_y_z_r' has no body ids, so interactions "
     r"cannot be matched to its spheres"),
    ("no-names-line", lambda L: L[:1] + L[2:], None, None,
     r"bed_particles.txt, line 2: no column-name line '# x y z r <attr names>'"),
    ("particle-field-count", lambda L: L[:4] + [L[4] + "\t7"] + L[5:], None, None,
     r"bed_particles.txt, line 5: found 19 fields \(expected 18 fields \(x y z r id vx vy vz"),
    ("particle-not-a-number", lambda L: _set(L, 6, 2, "abc"), None, None,
     r"bed_particles.txt, line 7, column 3: field 'abc' is not a number \(expected a number in "
     r"column 3 \(z\)\)"),
    ("no-id-attr", lambda L: [L[0], L[1].replace(" id ", " bodyid ")] + L[2:], None, None,
     r"bed_particles.txt, line 2: no 'id' column among x y z r bodyid"),
    ("id-rounded-by-%g", lambda L: _set(L, 3, 4, "1.23457e+06"), None, None,
     r"bed_particles.txt, line 4, column 5: id 1.23457e\+06 is above 999999, which textExt's "
     r"%g rounds"),
    ("duplicate-particle", lambda L: L + [L[2]], None, None,
     r"bed_particles.txt, line 153, column 5: body id 5 appears twice \(lines 3 and 153\)"),
    ("empty-interactions", None, lambda L: [], None,
     r"bed_interactions.txt: the file is empty"),
    ("interaction-not-a-number", None, lambda L: _set(L, 3, 9, "1,5e-3", " "), None,
     r"bed_interactions.txt, line 4, column 10: field '1,5e-3' is not a number \(expected a "
     r"number in column 10 \(Fnx\)\)"),
    ("interaction-field-count", None, lambda L: L[:2] + [" ".join(L[2].split()[:17])] + L[3:],
     None, r"bed_interactions.txt, line 3: found 17 fields \(expected 18 fields \(id1 id2 cpx"),
    ("unknown-body", None, lambda L: _set(L, 5, 1, "999", " "), None,
     r"bed_interactions.txt, line 6, column 2: body 999 \(id2\) is neither a particle nor a "
     r"listed wall"),
    ("twice", None, lambda L: L + [L[1]], None,
     rf"bed_interactions.txt, line {len(BED_I.read_text().splitlines()) + 1}: the interaction "
     rf"of bodies {min(map(int, FIRST_I[:2]))} and {max(map(int, FIRST_I[:2]))} is listed twice"),
    ("celldist-without-cell", None, lambda L: _set(L, 2, 15, "1", " "), None,
     r"bed_interactions.txt, line 3: interaction \d+-\d+ has cellDist \(1, 0, 0\): a periodic "
     r"run \(expected --cell LX,LY,LZ = O.cell.size"),
    ("headerless-14", None, lambda L: [" ".join(r.split()[:14]) for r in L[1:]], None,
     r"bed_interactions.txt, line 1: found 14 fields and no '# id1 id2 ...' header "
     r"\(expected 15 or 18 fields"),
    ("header-lacks-Fs", None, lambda L: [L[0].replace("Fsz", "Fsq")] + L[1:], None,
     r"bed_interactions.txt, line 1: the header lacks column 'Fsz'"),
    ("wall-file-bad-id", None, None, lambda L: L[:2] + ["one floor2"] + L[2:],
     r"bed_walls.txt, line 3, column 1: field 'one' is not a body id"),
    ("wall-file-twice", None, None, lambda L: L + [L[1]],
     r"bed_walls.txt, line 7: wall id 0 is listed twice"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed(tmp_path, case):
    _, pfn, ifn, wfn, pattern = case
    p, i, w = _write(tmp_path, pfn, ifn, wfn)
    with pytest.raises(sg.InputError) as info:
        sg.read(p, format="yade", contacts=i, walls=w)
    msg = str(info.value)
    assert "\n" not in msg
    assert re.search(pattern, msg), msg


def test_walls_not_named(tmp_path):
    with pytest.raises(sg.ReadError, match=r"bed_interactions.txt, line 2, column 1: body 2 "
                                           r"\(id1\) is not in the particle file \(expected ids "
                                           r"from the particle file; name wall bodies with "
                                           r"walls="):
        sg.read(BED_P, contacts=BED_I)


def test_bad_options():
    with pytest.raises(sg.InputError, match=r"option unit does not apply to format 'yade'"):
        sg.read(BED_P, contacts=BED_I, walls=BED_W, unit="si")
    with pytest.raises(sg.InputError, match=r"units: got 'cgs'; YADE works in SI only"):
        sg.read(BED_P, contacts=BED_I, walls=BED_W, units="cgs")
    with pytest.raises(sg.InputError, match=r"cell: the hSize matrix is not diagonal"):
        sg.read(PER_P, contacts=PER_I, cell=[[1, 0.1, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(sg.InputError, match=r"walls: 'floor' is not a body id"):
        sg.read(BED_P, contacts=BED_I, walls=["floor"])
