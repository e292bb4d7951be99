"""The LIGGGHTS reader on real LIGGGHTS 3.8.0 output (data/liggghts_bed: a settled bed of 300
spheres in a box of mesh walls), against LIGGGHTS's own pair stress, the per-particle force
balance, the column facts of compute_pair_gran_local.cpp (docs/formats.md), and a corpus of malformed files."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from dump_edit import data_line as _data_line
from dump_edit import set_field as _set_field
from stressgrid.io import _text
from stressgrid.io.liggghts import column_names

DATA = Path(__file__).resolve().parents[1] / "data" / "liggghts_bed"
ATOMS, PAIRS, WALLS = (DATA / f"bed.{k}.dump" for k in ("atoms", "pairs", "walls"))
DECK = DATA / "in.bed"
PAIR_KW = "pos vel id force force_normal force_tangential torque contactArea delta contactPoint"
WALL_KW = "pos vel id force force_normal force_tangential torque contactArea delta"
STEP = 200000


def _read(**kw):
    args = dict(format="liggghts", contacts=PAIRS, walls=WALLS, input=DECK)
    args.update(kw)
    return sg.read(ATOMS, **args)


@pytest.fixture(scope="module")
def snap():
    return _read()


def _raw(path):
    frame = _text.read_dump_frame(path, _text.index_frames(path), 0)
    return frame


# ---------------------------------------------------------------- the real fixture
def test_reads_the_real_fixture(snap):
    assert snap.n_particles == 300 and snap.n_contacts == 577 and snap.n_wall_contacts == 129
    assert snap.meta["step"] == STEP and snap.meta["walls"] is True
    np.testing.assert_array_equal(snap.gravity, [0.0, 0.0, -9.81])     # from fix gravity
    src = snap.meta["source"]
    assert src["format"] == "liggghts" and src["contact_points"] == "dumped (contactPoint)"
    assert src["mesh_names"] == ["floor", "xlo", "xhi", "ylo", "yhi"]
    assert sorted(set(snap.wall_label.tolist())) == [0, 1, 2, 3, 4]
    assert snap.data_acceleration is not None and snap.has_angular_velocity
    np.testing.assert_allclose(snap.meta["domain"][1], [0.022, 0.022, 0.062])
    np.testing.assert_allclose(snap.semi, 0.0015)
    # the walls carry the bed's weight, most of it on the floor (mesh 0)
    weight = snap.mass.sum() * 9.81
    assert snap.wall_force[:, 2].sum() == pytest.approx(weight, rel=1e-6)
    assert snap.wall_force[snap.wall_label == 0, 2].sum() > 0.5 * weight


def test_keywords_in_any_order_give_the_code_order(snap):
    """Columns follow the code's block order, whatever order the keywords were listed in."""
    shuffled = ("contactPoint delta torque force_tangential id vel contactArea force_normal "
                "pos force")
    a = _read(input=None, keywords=shuffled, wall_keywords=WALL_KW.split()[::-1])
    b = _read(input=None, keywords={"pgl": PAIR_KW}, wall_keywords={"wgl": WALL_KW},
              gravity=(0.0, 0.0, -9.81))
    for other in (a, b):
        np.testing.assert_array_equal(other.contact_force, snap.contact_force)
        np.testing.assert_array_equal(other.contact_point, snap.contact_point)
        np.testing.assert_array_equal(other.wall_force, snap.wall_force)
        np.testing.assert_array_equal(other.wall_point, snap.wall_point)
    assert column_names(shuffled)[12:18] == ["id1", "id2", "periodic", "fx", "fy", "fz"]
    assert column_names("heatFlux pos delta")[-1] == "heatFlux"
    assert column_names("pos id force history", n_columns=18)[-6:] == \
        [f"history{k}" for k in range(1, 7)]
    default = column_names("", wall=True, n_columns=25)            # the default keyword set
    assert default[:3] == ["cx", "cy", "cz"] and default[-4:] == \
        ["history1", "history2", "history3", "contactArea"]


def test_reader_contract(tmp_path):
    from reader_contract import check_reader
    frames = check_reader(ATOMS, tmp_path, n_frames=1, format="liggghts", contacts=PAIRS,
                          walls=WALLS, input=DECK)
    assert frames[0].n_contacts == 577


def test_reader_contract_multiframe(tmp_path):
    from reader_contract import check_reader
    out = {}
    for name, src in (("atoms", ATOMS), ("pairs", PAIRS), ("walls", WALLS)):
        text = src.read_text()
        out[name] = tmp_path / src.name
        out[name].write_text("".join(text.replace(f"ITEM: TIMESTEP\n{STEP}\n",
                                                  f"ITEM: TIMESTEP\n{STEP + k}\n")
                                     for k in range(3)))
    frames = check_reader(out["atoms"], tmp_path, n_frames=3, format="liggghts",
                          contacts=out["pairs"], walls=out["walls"], input=DECK)
    assert [f.meta["step"] for f in frames] == [STEP, STEP + 1, STEP + 2]


def test_force_balance_per_particle(snap):
    """sum of contact forces (+F on id1, -F on id2) + wall forces + m g = m a (a = fx/m)."""
    total = np.zeros((snap.n_particles, 3))
    np.add.at(total, snap.contact_i, snap.contact_force)
    np.add.at(total, snap.contact_j, -snap.contact_force)
    np.add.at(total, snap.wall_i, snap.wall_force)
    weight = snap.mass.max() * 9.81
    residual = total + snap.mass[:, None] * snap.gravity - snap.mass[:, None] * snap.data_acceleration
    assert np.abs(residual).max() < 1e-12 * weight               # 3.5e-15 observed
    flipped = -total + snap.mass[:, None] * snap.gravity - snap.mass[:, None] * snap.data_acceleration
    assert np.abs(flipped).max() > weight                        # the sign matters
    assert np.abs(snap.mass[:, None] * snap.data_acceleration).max() < 1e-2 * weight   # at rest


def test_weber_equals_liggghts_pair_stress(snap):
    """compute stress/atom pair, summed: xx yy zz xy xz yz = -sum r_a F_b with r = x1 - x2 and F
    on atom 1, i.e. V*Weber with the position index first (the dump has %.17g precision)."""
    ref = json.loads((DATA / "pair_stress.json").read_text())
    assert ref["step"] == STEP
    virial = np.array(ref["value"])
    w = sg.stress(snap, "weber", volume=1.0)          # V sigma, all contacts internal
    ours = np.array([w[0, 0], w[1, 1], w[2, 2], w[1, 0], w[2, 0], w[2, 1]])
    np.testing.assert_allclose(ours, virial, rtol=0, atol=1e-9 * np.abs(virial).max())
    transposed = np.array([w[0, 0], w[1, 1], w[2, 2], w[0, 1], w[0, 2], w[1, 2]])
    assert np.abs(transposed - virial).max() > 1e-4 * np.abs(virial).max()
    assert np.all(virial[:3] < 0)                     # compression is negative


def test_bagi_is_nearly_symmetric_at_rest(snap):
    bagi = sg.stress(snap, "bagi")
    assert sg.rai(bagi) < 1e-3                                        # 4.5e-5 observed
    lever = sg.stress(_read(wall_point="lever_arm"), "bagi")
    assert sg.rai(lever) < 1e-7                                       # 3.3e-9 observed
    assert sg.rai(lever) < 0.01 * sg.rai(bagi)


def test_column_facts_on_the_real_file(snap):
    """What LIGGGHTS writes (compute_pair_gran_local.cpp), checked column by column on the file."""
    atoms, pairs, walls = _raw(ATOMS), _raw(PAIRS), _raw(WALLS)
    A = dict(zip(atoms.names, atoms.data.T))
    P = dict(zip(column_names(PAIR_KW), pairs.data.T))
    W = dict(zip(column_names(WALL_KW, wall=True), walls.data.T))
    row = {int(i): k for k, i in enumerate(A["id"])}
    ri = np.array([row[int(i)] for i in P["id1"]])
    rj = np.array([row[int(i)] for i in P["id2"]])
    x = np.column_stack([A["x"], A["y"], A["z"]])
    r = A["radius"]
    vec = lambda t, *names: np.column_stack([t[n] for n in names])  # noqa: E731
    np.testing.assert_array_equal(vec(P, "x1", "y1", "z1"), x[ri])
    np.testing.assert_array_equal(vec(P, "x2", "y2", "z2"), x[rj])
    d = np.linalg.norm(x[rj] - x[ri], axis=1)
    np.testing.assert_allclose(P["delta"], r[ri] + r[rj] - d, rtol=0, atol=1e-18)
    cp = (x[ri] * r[rj, None] + x[rj] * r[ri, None]) / (r[ri] + r[rj])[:, None]
    np.testing.assert_allclose(vec(P, "cpx", "cpy", "cpz"), cp, rtol=0, atol=1e-18)
    f = vec(P, "fx", "fy", "fz")
    np.testing.assert_allclose(vec(P, "fnx", "fny", "fnz") + vec(P, "ftx", "fty", "ftz"), f,
                               rtol=0, atol=1e-15)
    # torque = (c - x_i) x F, not divided by a radius or a diameter
    np.testing.assert_allclose(vec(P, "tqx", "tqy", "tqz"), np.cross(cp - x[ri], f), rtol=1e-9,
                               atol=1e-20)
    assert 0.3 < np.mean(P["id1"] < P["id2"]) < 0.7         # pairs are not id-ordered
    assert np.all(P["periodic"] == 0) and np.all(P["delta"] > 0)
    # wall rows: contact point on the mesh plane, then the particle position; mesh, tri, id
    rw = np.array([row[int(i)] for i in W["id"]])
    np.testing.assert_array_equal(vec(W, "x", "y", "z"), x[rw])
    c = vec(W, "cx", "cy", "cz")
    plane = {0: (2, 0.0), 1: (0, 0.0), 2: (0, 0.021), 3: (1, 0.0), 4: (1, 0.021)}
    for mesh, (axis, at) in plane.items():
        sel = W["mesh"] == mesh
        assert sel.any()
        np.testing.assert_allclose(c[sel, axis], at, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(c - x[rw], axis=1), r[rw] - W["delta"], rtol=0,
                               atol=1e-18)
    assert set(np.unique(W["tri"])) <= {0, 1}
    assert np.all(vec(W, "fx", "fy", "fz")[W["mesh"] == 0][:, 2] > 0)   # the floor pushes up
    u = (c - x[rw]) / np.linalg.norm(c - x[rw], axis=1)[:, None]
    arm = (r[rw] - 0.5 * W["delta"])[:, None] * u
    np.testing.assert_allclose(vec(W, "tqx", "tqy", "tqz"),
                               np.cross(arm, vec(W, "fx", "fy", "fz")), rtol=1e-9, atol=1e-20)
    # the reader's contacts are these rows
    np.testing.assert_array_equal(snap.ids[snap.contact_i], P["id1"])
    np.testing.assert_array_equal(snap.contact_force, f)
    np.testing.assert_array_equal(snap.wall_point, c)


def _drop_columns(src, dst, first, count):
    """Remove columns first..first+count-1 (1-based) of a dump local, renumbering c_ID[k]."""
    out, in_data = [], False
    for line in src.read_text().splitlines():
        if line.startswith("ITEM: ENTRIES"):
            names = line.split()[2:]
            cid = names[0].split("[")[0]
            out.append("ITEM: ENTRIES " + " ".join(f"{cid}[{k}]" for k in
                                                   range(1, len(names) - count + 1)))
            in_data = True
        elif line.startswith("ITEM:"):
            out.append(line)
            in_data = False
        elif in_data:
            f = line.split()
            out.append(" ".join(f[:first - 1] + f[first - 1 + count:]))
        else:
            out.append(line)
    dst.write_text("\n".join(out) + "\n")
    return dst


def test_contact_points_rebuilt_without_contact_point_keyword(snap, tmp_path):
    pairs = _drop_columns(PAIRS, tmp_path / "pairs.dump", 30, 3)
    other = _read(contacts=pairs, input=None, keywords=PAIR_KW.replace("contactPoint", ""),
                  wall_keywords=WALL_KW)
    assert other.meta["source"]["contact_points"] == "rebuilt from radii (spheres)"
    np.testing.assert_allclose(other.contact_point, snap.contact_point, rtol=0, atol=1e-17)  # equal radii
    np.testing.assert_array_equal(other.contact_force, snap.contact_force)
    # force from force_normal + force_tangential when 'force' is not dumped
    noforce = _drop_columns(PAIRS, tmp_path / "noforce.dump", 16, 3)
    third = _read(contacts=noforce, input=None, keywords=PAIR_KW.replace("force ", ""),
                  wall_keywords=WALL_KW)
    np.testing.assert_allclose(third.contact_force, snap.contact_force, rtol=0, atol=1e-15)


def test_columns_of_other_computes_are_kept_aside(snap, tmp_path):
    """A dump local may add columns of another compute (here property/local patom1 patom2)."""
    out, in_data = [], False
    for line in PAIRS.read_text().splitlines():
        if line.startswith("ITEM: ENTRIES"):
            line += " c_pl[1] c_pl[2]"
            in_data = True
        elif in_data:
            f = line.split()
            line = " ".join(f + [f[12], f[13]])
        out.append(line)
    pairs = tmp_path / "pairs.dump"
    pairs.write_text("\n".join(out) + "\n")
    script = tmp_path / "in.two"
    script.write_text(DECK.read_text() + "compute pl all property/local patom1 patom2\n")
    for kw in ({"input": script}, {"input": script, "keywords": PAIR_KW}):
        other = _read(contacts=pairs, **kw)
        np.testing.assert_array_equal(other.contact_force, snap.contact_force)
        np.testing.assert_array_equal(other.contact_point, snap.contact_point)
    with pytest.raises(sg.ReadError, match=r"pairs.dump: column 'c_pl\[1\]' comes from compute "
                                           r"'pl', whose keywords are unknown"):
        _read(contacts=pairs, input=None, keywords={"pgl": PAIR_KW}, wall_keywords=WALL_KW)
    with pytest.raises(sg.InputError, match=r"pairs.dump: columns come from computes pgl, pl; "
                                            r"pass keywords= as a dict"):
        _read(contacts=pairs, input=None, keywords=PAIR_KW, wall_keywords=WALL_KW)


def test_liggghts_extension_is_detected_and_dump_stays_lammps(tmp_path):
    for src in (ATOMS, PAIRS, WALLS):
        shutil.copy(src, tmp_path / src.name.replace(".dump", ".liggghts"))
    shutil.copy(DECK, tmp_path / "in.bed")
    with sg.open(tmp_path / "bed.atoms.liggghts", contacts=tmp_path / "bed.pairs.liggghts",
                 walls=tmp_path / "bed.walls.liggghts", input=tmp_path / "in.bed") as frames:
        assert type(frames).format_name == "liggghts"
        assert frames[0].n_contacts == 577
    with sg.open(ATOMS) as frames:                 # .dump: still LAMMPS's
        assert type(frames).format_name == "lammps"
    assert "liggghts" in sg.formats()


def test_periodic_pairs_use_minimum_image(tmp_path):
    """Two spheres touching across a periodic x boundary: pos columns are remapped into the box,
    the branch vector is the minimum image, the contact point sits next to id1."""
    L, r = 0.01, 0.001
    xa, xb = 0.0004, L - 0.0014               # gap across the boundary: 0.0018 < 2r
    atoms = tmp_path / "p.atoms.dump"
    atoms.write_text(
        "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp ff ff\n"
        f"0 {L}\n0 {L}\n0 {L}\nITEM: ATOMS id type x y z vx vy vz fx fy fz radius mass\n"
        f"1 1 {xa} 0.005 0.005 0 0 0 0 0 0 {r} 1e-5\n"
        f"2 1 {xb} 0.005 0.005 0 0 0 0 0 0 {r} 1e-5\n")
    pairs = tmp_path / "p.pairs.dump"
    cp_x = xa - 0.0009                         # LIGGGHTS: from the ghost image of 2, outside
    pairs.write_text(
        "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS pp ff ff\n"
        f"0 {L}\n0 {L}\n0 {L}\nITEM: ENTRIES c_c[1] c_c[2] c_c[3] c_c[4] c_c[5] c_c[6] c_c[7] "
        "c_c[8] c_c[9] c_c[10] c_c[11] c_c[12] c_c[13] c_c[14] c_c[15] c_c[16]\n"
        f"{xa} 0.005 0.005 {xb} 0.005 0.005 1 2 1 0.5 0 0 0.0002 {cp_x} 0.005 0.005\n")
    s = sg.read(atoms, format="liggghts", contacts=pairs, keywords="pos id force delta "
                "contactPoint", gravity=(0, 0, 0))
    assert s.meta["periodic"] == (True, False, False)
    np.testing.assert_allclose(s.contact_point[0], [cp_x, 0.005, 0.005])
    np.testing.assert_allclose(s.normal[0], [-1, 0, 0])              # i -> j through x = 0
    w = sg.stress(s, "weber", volume=1.0)
    assert w[0, 0] == pytest.approx(0.5 * -0.0018)                   # f_x l_x, l = -0.0018
    no_cp = _drop_columns(pairs, tmp_path / "p2.pairs.dump", 14, 3)
    rebuilt = sg.read(atoms, format="liggghts", contacts=no_cp, keywords="pos id force delta",
                      gravity=(0, 0, 0))
    np.testing.assert_allclose(rebuilt.contact_point[0], [xa - 0.0009, 0.005, 0.005])
    assert rebuilt.overlap[0] == pytest.approx(0.0002)


# ---------------------------------------------------------------- malformed corpus


def _header(lines, old, new):
    return [line.replace(old, new) if line.startswith("ITEM: ENTRIES") else line
            for line in lines]


MALFORMED = [
    # (which file, mutation, options, expected message regex)
    ("pairs", lambda L: L[:40], {},
     r"bed.pairs.dump, line 41: frame at timestep 200000 is truncated: 31 of 577 rows"),
    ("pairs", lambda L: [L[k] + (" 7" if k == _data_line(L, 4) else "") for k in range(len(L))],
     {}, r"bed.pairs.dump, line 14: found 33 fields \(expected 32 fields"),
    ("pairs", lambda L: _set_field(L, 2, 16, "abc"), {},
     r"bed.pairs.dump, line 12, column 17: field 'abc' is not a number \(expected a number in "
     r"column 17 \(c_pgl\[17\]\)\)"),
    ("pairs", lambda L: L, {"input": None, "keywords": PAIR_KW.replace("force ", "")
                            .replace("force_normal", "").replace("force_tangential", "")
                            + " torque_normal torque_tangential ms_id heatFlux",
                            "wall_keywords": WALL_KW},
     r"bed.pairs.dump: no contact force columns \(keyword 'force'\) \(expected compute "
     r"pair/gran/local ... force ... \(the force on id1\), or force_normal and "
     r"force_tangential\)"),
    ("pairs", lambda L: _set_field(L, 2, 13, "99999"), {},
     r"bed.pairs.dump, line 12: contact row 3 names atom 99999, which is not in the atoms "
     r"frame"),
    ("pairs", lambda L: _set_field(L, 0, 12, "12.5"), {},
     r"bed.pairs.dump, line 10, column 13: id1 12.5 is not an integer"),
    ("pairs", lambda L: L[:1] + ["200001"] + L[2:], {},
     r"bed.pairs.dump: frame 0 is timestep 200001 but the atoms frame is timestep 200000 "
     r"\(expected the same timesteps in both\)"),
    ("walls", lambda L: L[:1] + ["199999"] + L[2:], {},
     r"bed.walls.dump: frame 0 is timestep 199999 but the atoms frame is timestep 200000"),
    ("pairs", lambda L: L, {"input": None, "wall_keywords": WALL_KW},
     r"bed.pairs.dump: column 'c_pgl\[1\]' comes from compute 'pgl', whose keywords are "
     r"unknown \(expected --keywords 'pos id force ...' \(the compute's keywords\) or "
     r"--script in.script defining compute pgl pair/gran/local \(Python: keywords= or "
     r"input=\)\)"),
    ("pairs", lambda L: _header(L, "c_pgl[32]", "c_pgl[33]"), {},
     r"bed.pairs.dump: column 'c_pgl\[33\]' is past the 32 columns of compute 'pgl'"),
    ("pairs", lambda L: L, {"input": None, "keywords": "pos id forces",
                            "wall_keywords": WALL_KW},
     r"bed.pairs.dump: keywords: unknown compute pair/gran/local keyword 'forces'"),
    ("pairs", lambda L: [], {}, r"bed.pairs.dump: the file is empty"),
    ("atoms", lambda L: [], {}, r"bed.atoms.dump: the file is empty"),
    ("pairs", lambda L: L + L, {},
     r"bed.pairs.dump: has 2 frames but the atoms dump bed.atoms.dump has 1"),
    ("pairs", lambda L: _set_field(L, 1, 0, "0.0123"), {},
     r"bed.pairs.dump, line 11, column 1: row 2: the position of id1 in the pos columns "
     r"differs from the atoms dump"),
    ("walls", lambda L: _set_field(L, 0, 14, "77777"), {},
     r"bed.walls.dump, line 10: wall row 1 names atom 77777, which is not in the atoms frame"),
    ("walls", lambda L: _set_field(L, 3, 12, "-0.5"), {},
     r"bed.walls.dump, line 13, column 13: mesh -0.5 is not an integer"),
    ("walls", lambda L: L, {"input": None, "keywords": PAIR_KW, "wall_keywords": "id force"},
     r"bed.walls.dump: column 'c_wgl\[7\]' is past the 6 columns of compute 'wgl'"),
]


@pytest.mark.parametrize("which, mutate, options, message", MALFORMED)
def test_malformed_files_give_one_line_errors(tmp_path, which, mutate, options, message):
    files = {"atoms": ATOMS, "pairs": PAIRS, "walls": WALLS}
    bad = tmp_path / files[which].name
    lines = mutate(files[which].read_text().splitlines())
    bad.write_text("\n".join(lines) + "\n" if lines else "")
    paths = {k: (bad if k == which else v) for k, v in files.items()}
    args = {"input": DECK}
    args.update(options)
    before = sorted(tmp_path.iterdir())
    with pytest.raises(sg.InputError, match=message) as info:
        sg.read(paths["atoms"], format="liggghts", contacts=paths["pairs"],
                walls=paths["walls"], **args)
    assert "\n" not in str(info.value)
    assert sorted(tmp_path.iterdir()) == before          # nothing written


def test_files_swapped_or_of_the_wrong_kind(tmp_path):
    with pytest.raises(sg.ReadError, match=r"bed.walls.dump: compute 'wgl' is wall/gran/local "
                                           r"in in.bed, but this file was given as contacts="):
        sg.read(ATOMS, format="liggghts", contacts=WALLS, input=DECK)
    with pytest.raises(sg.ReadError, match=r"bed.atoms.dump: is a dump custom \(ATOMS\), not a "
                                           r"dump local"):
        sg.read(ATOMS, format="liggghts", contacts=ATOMS, input=DECK)
    with pytest.raises(sg.ReadError, match=r"bed.pairs.dump: is a dump local \(ENTRIES\), not an "
                                           r"atoms dump"):
        sg.read(PAIRS, format="liggghts", input=DECK)
    script = tmp_path / "in.bad"
    script.write_text("fix g all gravity v_g vector 0 0 -1\n")
    with pytest.raises(sg.InputError, match=r"in.bad, line 1: cannot read the gravity fix"):
        sg.read(ATOMS, format="liggghts", input=script)
    with pytest.raises(sg.InputError, match=r"wall_point: got 'middle'"):
        sg.read(ATOMS, format="liggghts", wall_point="middle")


def test_cli_reads_liggghts_dumps(capsys):
    from stressgrid.cli import main
    assert main(["compare-formulas", str(ATOMS), "--format", "liggghts", "--contacts",
                 str(PAIRS), "--walls", str(WALLS), "--script", str(DECK), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["internal"] == 577 and report["counts"]["wall"] == 129
    assert report["formulas"]["bagi"]["rai"] < 1e-3


def test_walls_declared_in_the_deck_but_not_given():
    """The deck's fix wall/gran marks the system as walled: derived kinematics then refuse."""
    snap = sg.read(ATOMS, format="liggghts", contacts=PAIRS, input=DECK)
    assert snap.meta["walls"] is True and not snap.has_wall_contacts
    with pytest.raises(sg.InputError, match=r"this system has walls and no wall contacts"):
        sg.stress(snap, "desaxce", kinematics="derived")
