"""The LAMMPS reader on the real dumps of data/lammps_bed, against LAMMPS's own pair virial, the
canonical tables made from the same run, and a corpus of malformed files."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from dump_edit import data_line as _data_line
from dump_edit import set_field as _set_field

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
ATOMS, PAIRS, WALLS = (BED / f"bed.{k}.dump" for k in ("atoms", "pairs", "walls"))


@pytest.fixture(scope="module")
def dumps():
    return sg.read(ATOMS, contacts=PAIRS, walls=WALLS)


@pytest.fixture(scope="module")
def tables():
    return sg.read(BED / "particles.csv", contacts=BED / "contacts.csv", walls=BED / "walls.csv")


def test_format_is_sniffed_and_frames_indexed(dumps):
    with sg.open(ATOMS, contacts=PAIRS, walls=WALLS) as frames:
        assert type(frames).format_name == "lammps"
        assert len(frames) == 1 and len(frames[:]) == 1 and len(list(frames)) == 1
        assert frames[-1].meta["step"] == 150000
    assert dumps.n_particles == 600 and dumps.n_contacts == 1224 and dumps.n_wall_contacts == 207
    assert dumps.meta["domain"][1][2] == pytest.approx(0.08)
    assert dumps.data_acceleration is not None          # fx fy fz (total force) give accelerations


def test_weber_equals_lammps_pair_virial(dumps):
    """LAMMPS's compute stress/atom NULL pair, summed: xx yy zz xy xz yz = -sum r_a F_b with
    r = x1 - x2, F on atom 1, i.e. V*Weber with the position index first."""
    virial = np.array(json.loads((BED / "pair_virial.json").read_text())["value"])
    V = 1.0
    w = sg.stress(dumps, "weber", volume=V)      # V sigma, all contacts internal
    ours = np.array([w[0, 0], w[1, 1], w[2, 2], w[1, 0], w[2, 0], w[2, 1]])
    np.testing.assert_allclose(ours, virial, rtol=0, atol=1e-9 * np.abs(virial).max())


def test_dumps_and_tables_give_the_same_snapshot(dumps, tables):
    np.testing.assert_array_equal(dumps.ids, tables.ids)
    np.testing.assert_allclose(dumps.x, tables.x, rtol=1e-15)
    np.testing.assert_array_equal(dumps.ids[dumps.contact_i], tables.ids[tables.contact_i])
    np.testing.assert_allclose(dumps.contact_force, tables.contact_force, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(dumps.contact_point, tables.contact_point, rtol=1e-12)
    for name in sg.FORMULAS:
        np.testing.assert_allclose(sg.stress(dumps, name, kinematics="derived"),
                                   sg.stress(tables, name, kinematics="derived"),
                                   rtol=1e-9, atol=1e-9)


def test_round_trip_to_native(dumps, tmp_path):
    sg.write(tmp_path / "bed.h5", dumps)
    back = sg.read(tmp_path / "bed.h5")
    np.testing.assert_array_equal(back.contact_force, dumps.contact_force)
    np.testing.assert_array_equal(back.data_acceleration, dumps.data_acceleration)
    np.testing.assert_array_equal(sg.stress(back, "desaxce"), sg.stress(dumps, "desaxce"))


def test_opaque_compute_columns_mapped_by_script_or_option(dumps, tmp_path):
    text = PAIRS.read_text().splitlines()
    header = [k for k, line in enumerate(text) if line.startswith("ITEM: ENTRIES")][0]
    names = text[header].split()[2:]
    pl = [n for n in names if n not in ("index", "patom1", "patom2")]
    opaque = ["index", "c_pp[1]", "c_pp[2]"] + [f"c_pl[{k}]" for k in range(1, len(pl) + 1)]
    text[header] = "ITEM: ENTRIES " + " ".join(opaque)
    pairs = tmp_path / "pairs.dump"
    pairs.write_text("\n".join(text) + "\n")
    script = tmp_path / "in.bed"
    script.write_text(f"compute pl all pair/local {' '.join(pl)} cutoff radius\n"
                      "compute pp all property/local patom1 patom2 cutoff radius\n")
    a = sg.read(ATOMS, contacts=pairs, walls=WALLS, input=script)
    b = sg.read(ATOMS, contacts=pairs, walls=WALLS,
                computes={"pl": " ".join(pl), "pp": "property/local patom1 patom2"})
    for snap in (a, b):
        np.testing.assert_array_equal(snap.contact_force, dumps.contact_force)
    with pytest.raises(sg.ReadError, match=r"column 'c_pp\[1\]' comes from compute 'pp', whose "
                                           r"keywords are unknown"):
        sg.read(ATOMS, contacts=pairs)


def test_units_cgs():
    from stressgrid.io._text import DumpFrame
    from stressgrid.io.lammps import atoms_table
    names = ["id", "x", "y", "z", "vx", "vy", "vz", "radius", "mass", "fx", "fy", "fz"]
    row = [1, 10.0, 20.0, 30.0, 1.0, 2.0, 3.0, 0.15, 0.02, 100.0, 0.0, -196.2]
    frame = DumpFrame(0, None, 1, "ATOMS", ("ff",) * 3, np.zeros(3), np.full(3, 50.0), names,
                      np.array([row], float))
    cols, meta = atoms_table(frame, "mem", units="cgs")
    assert cols["x"][0] == pytest.approx(0.10) and cols["vx"][0] == pytest.approx(0.01)
    assert cols["radius"][0] == pytest.approx(0.0015) and cols["mass"][0] == pytest.approx(2e-5)
    # 100 dyne on 0.02 g: a = 5000 cm/s^2 = 50 m/s^2
    assert cols["ax"][0] == pytest.approx(50.0) and cols["az"][0] == pytest.approx(-98.1)
    assert meta["domain"][1][0] == pytest.approx(0.5)


# ---------------------------------------------------------------- malformed corpus
def _mutate(src: Path, fn):
    lines = fn(src.read_text().splitlines())
    return "\n".join(lines) + "\n" if lines else ""




MALFORMED = [
    # (which file, mutation, expected message regex)
    ("atoms", lambda L: L[:20], r"atoms.dump, line 21: frame at timestep 150000 is truncated: "
                                r"11 of 600 rows"),
    ("atoms", lambda L: _set_field(L, 3, 2, "abc"), r"line 13, column 3: field 'abc' is not a "
                                                    r"number \(expected a number in column 3 \(x\)\)"),
    ("atoms", lambda L: [L[k] + (" 7" if k == _data_line(L, 5) else "") for k in range(len(L))],
     r"line 15: found 17 fields \(expected 16 fields"),
    ("atoms", lambda L: [L[k] if k != _data_line(L, 6) else " ".join(L[k].split()[:-1])
                         for k in range(len(L))], r"line 16: found 15 fields \(expected 16"),
    ("atoms", lambda L: [], r"the file is empty"),
    ("atoms", lambda L: ["hello"] + L, r"line 1: does not start with an ITEM: line"),
    ("atoms", lambda L: L[:1] + ["x150000"] + L[2:], r"line 2: 'x150000' is not a timestep"),
    ("atoms", lambda L: L + L[:9] + L[9:12], r"bed.pairs.dump: has 1 frames but the atoms dump "
                                             r"bed.atoms.dump has 2"),
    ("atoms", lambda L: [l.replace(" radius mass", " mass") if l.startswith("ITEM: ATOMS") else l
                         for l in L], r"found 16 fields \(expected 15 fields"),
    ("atoms", lambda L: [re.sub(r" radius( |$)", r" rad\1", l) if l.startswith("ITEM: ATOMS")
                         else l for l in L], r"no 'radius' or 'diameter' column"),
    ("atoms", lambda L: [l.replace("ITEM: ATOMS id", "ITEM: ATOMS idx") if l.startswith("ITEM:")
                         else l for l in L], r"no 'id' column"),
    ("atoms", lambda L: L[:2] + ["ITEM: NUMBER OF BEES", "600"] + L[4:],
     r"atoms.dump, line 3: unknown item 'NUMBER OF BEES'"),
    ("pairs", lambda L: [l.replace(" p1 p2 p3 ", " q1 q2 q3 ") if l.startswith("ITEM: ENTRIES")
                         else l for l in L], r"no tangential force columns p1 p2 p3"),
    ("pairs", lambda L: [l.replace(" fx fy fz ", " gx gy gz ") if l.startswith("ITEM: ENTRIES")
                         else l for l in L], r"no 'fx' column \(the normal force\)"),
    ("pairs", lambda L: _set_field(L, 2, 1, "99999"), r"contact row 3 names atom 99999, which is "
                                                      r"not in the atoms frame"),
    ("pairs", lambda L: L[:1] + ["150001"] + L[2:], r"frame 0 is timestep 150001 but the atoms "
                                                    r"frame is timestep 150000"),
    ("pairs", lambda L: L + L, r"has 2 frames but the atoms dump bed.atoms.dump has 1"),
    ("pairs", lambda L: _set_field(L, 0, 7, "1e-9 5"), r"found 24 fields"),
    ("walls", lambda L: [l.replace("f_wzlo[3]", "f_wzlo[9]") if l.startswith("ITEM: ATOMS") else l
                         for l in L], r"wall fix 'wzlo' lacks column f_wzlo\[3\]"),
    ("walls", lambda L: _set_field(L, 0, 0, "77777"), r"wall row 1 names atom 77777"),
    ("walls", lambda L: [l.replace("ITEM: ATOMS id", "ITEM: ATOMS ident") if l.startswith("ITEM:")
                         else l for l in L], r"no 'id' column"),
]


@pytest.mark.parametrize("which, mutate, message", MALFORMED)
def test_malformed_files_give_one_line_errors(tmp_path, which, mutate, message):
    files = {"atoms": ATOMS, "pairs": PAIRS, "walls": WALLS}
    bad = tmp_path / files[which].name
    bad.write_text(_mutate(files[which], mutate))
    paths = {k: (bad if k == which else v) for k, v in files.items()}
    before = sorted(tmp_path.iterdir())
    with pytest.raises(sg.InputError, match=message) as info:
        sg.read(paths["atoms"], format="lammps", contacts=paths["pairs"], walls=paths["walls"])
    assert "\n" not in str(info.value)
    assert sorted(tmp_path.iterdir()) == before          # nothing written


def test_second_frame_truncated(tmp_path):
    lines = ATOMS.read_text().splitlines()
    bad = tmp_path / "two.dump"
    bad.write_text("\n".join(lines + lines[:9] + lines[9:12]) + "\n")
    with sg.open(bad) as frames:
        assert len(frames) == 2
        assert frames[0].n_particles == 600           # frame 0 reads without frame 1
        with pytest.raises(sg.ReadError, match=r"two.dump, line 622: frame at timestep 150000 "
                                               r"is truncated: 3 of 600 rows"):
            frames[1]


def test_cli_reads_lammps_dumps(capsys):
    from stressgrid.cli import main
    assert main(["compare-formulas", str(ATOMS), "--contacts", str(PAIRS), "--walls", str(WALLS),
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["checks"]["at_rest"] and report["counts"]["wall"] == 207
    assert report["formulas"]["bagi"]["rai"] < 1e-4


def test_reader_contract(tmp_path):
    from reader_contract import check_reader
    check_reader(ATOMS, tmp_path, n_frames=1, contacts=PAIRS, walls=WALLS)


def test_reader_contract_multiframe(tmp_path):
    """Three frames (the same bed shifted in time) in each of the three files."""
    from reader_contract import check_reader
    out = {}
    for name, src in (("atoms", ATOMS), ("pairs", PAIRS), ("walls", WALLS)):
        text = src.read_text()
        frames = [text.replace("ITEM: TIMESTEP\n150000\n", f"ITEM: TIMESTEP\n{150000 + k}\n")
                  for k in range(3)]
        out[name] = tmp_path / src.name
        out[name].write_text("".join(frames))
    frames = check_reader(out["atoms"], tmp_path, n_frames=3, contacts=out["pairs"],
                          walls=out["walls"])
    assert [f.meta["step"] for f in frames] == [150000, 150001, 150002]


def test_pieces_give_the_same_frame(monkeypatch, dumps):
    """Data parsed in tiny pieces (as a huge file would be) give the same arrays and errors."""
    from stressgrid.io import _text
    monkeypatch.setattr(_text, "PIECE_BYTES", 997)
    small = sg.read(ATOMS, contacts=PAIRS, walls=WALLS)
    np.testing.assert_array_equal(small.x, dumps.x)
    np.testing.assert_array_equal(small.contact_force, dumps.contact_force)


def test_errors_in_late_pieces_name_the_right_line(monkeypatch, tmp_path):
    from stressgrid.io import _text
    monkeypatch.setattr(_text, "PIECE_BYTES", 997)
    lines = ATOMS.read_text().splitlines()
    lines[9 + 450] = lines[9 + 450].replace(" ", " x", 1)
    bad = tmp_path / "a.dump"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(sg.ReadError, match=r"a.dump, line 460, column 2: field 'x1' is not a "
                                           r"number"):
        sg.read(bad)


def test_pair_local_neighbours_without_force_or_overlap_are_dropped(tmp_path):
    """compute pair/local without 'cutoff radius' lists every neighbour pair in the force
    cutoff: rows with no force and no overlap are not contacts (and are counted)."""
    from pathlib import Path as _P

    import stressgrid as _sg

    bed = _P(__file__).resolve().parents[1] / "data" / "lammps_bed"
    lines = (bed / "bed.pairs.dump").read_text().splitlines(keepends=True)
    at = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ENTRIES")) + 1
    names = lines[at - 1].split()[2:]
    rows = lines[at:]
    # two far-apart atoms listed as neighbours, with zero force
    extra = []
    for a, b in ((1, 600), (2, 599)):
        f = ["0"] * len(names)
        f[names.index("index")] = str(len(rows) + len(extra) + 1)
        f[names.index("patom1")], f[names.index("patom2")] = str(a), str(b)
        f[names.index("dist")] = f[names.index("dx")] = "0.02"    # far apart: no overlap
        extra.append(" ".join(f) + "\n")
    count_at = next(k for k, line in enumerate(lines) if line.startswith("ITEM: NUMBER OF"))
    lines[count_at + 1] = f"{len(rows) + len(extra)}\n"
    out = tmp_path / "pairs.dump"
    out.write_text("".join(lines[:at] + rows[:10] + extra + rows[10:]))
    plain = _sg.read(bed / "bed.atoms.dump", contacts=bed / "bed.pairs.dump")
    snap = _sg.read(bed / "bed.atoms.dump", contacts=out)
    assert snap.n_contacts == plain.n_contacts
    assert snap.meta["source"]["separated_pairs_dropped"] == 2
    assert np.array_equal(_sg.stress(snap, "bagi"), _sg.stress(plain, "bagi"))
    with _sg.open(bed / "bed.atoms.dump", contacts=out) as reader:
        streamed = _sg.grid_stress(reader.stream(chunk_rows=7), "weber", (2, 2, 2)).sigma
    assert streamed.tobytes() == _sg.grid_stress(plain, "weber", (2, 2, 2)).sigma.tobytes()
