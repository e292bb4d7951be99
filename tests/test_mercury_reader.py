"""The MercuryDPM reader on a format-faithful conversion of the LAMMPS bed (tests/data/mercury),
against the canonical tables, the force balance that fixes the sign conventions, the reader
contract, several snapshots, legacy and MPI variants, and malformed files."""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from reader_contract import check_reader

HERE = Path(__file__).resolve().parent
FIX = HERE / "data" / "mercury"
BED = HERE.parents[0] / "data" / "lammps_bed"
DATA, FSTAT = FIX / "run.data", FIX / "run.fstat"

_spec = importlib.util.spec_from_file_location("mercury_fixture", FIX / "make_fixture.py")
mf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mf)

KW = {"density": 2650.0, "wall_names": mf.WALLS}


@pytest.fixture(scope="module")
def snap():
    return sg.read(DATA, contacts=FSTAT, **KW)


@pytest.fixture(scope="module")
def tables():
    return sg.read(BED / "particles.csv", contacts=BED / "contacts.csv", walls=BED / "walls.csv")


def _pair_table(s):
    """{(lo id, hi id): (force on lo, contact point)} of a snapshot's pair contacts."""
    i, j = s.ids[s.contact_i], s.ids[s.contact_j]
    f = np.where((i < j)[:, None], s.contact_force, -s.contact_force)
    return {(min(a, b), max(a, b)): (f[k], s.contact_point[k]) for k, (a, b) in enumerate(zip(i, j))}


def test_registered_and_sniffed():
    assert "mercury" in sg.formats()
    with sg.open(DATA, contacts=FSTAT, density=2650) as frames:
        assert type(frames).format_name == "mercury" and len(frames) == 1
    head = DATA.read_bytes()[:4096]
    assert sg.io.mercury.sniff_data(head, DATA)
    assert not sg.io.mercury.sniff_data(FSTAT.read_bytes()[:4096], FSTAT)


def test_reads_back_the_canonical_tables(snap, tables):
    assert (snap.n_particles, snap.n_contacts, snap.n_wall_contacts) == (600, 1224, 207)
    np.testing.assert_array_equal(snap.ids + 1, tables.ids)          # id = row index
    np.testing.assert_allclose(snap.x, tables.x, rtol=1e-14)
    np.testing.assert_allclose(snap.mass, tables.mass, rtol=1e-14)
    np.testing.assert_allclose(snap.w, tables.w, rtol=1e-9, atol=0)
    assert snap.meta["time"] == pytest.approx(0.6271601155, abs=1e-12)
    ours, theirs = _pair_table(snap), _pair_table(tables)
    assert {(a + 1, b + 1) for a, b in ours} == set(theirs)
    for (a, b), (f, c) in ours.items():
        f_t, c_t = theirs[(a + 1, b + 1)]
        assert np.linalg.norm(f - f_t) <= 1e-9 * np.linalg.norm(f_t)
        assert np.linalg.norm(c - c_t) <= 1e-9 * np.linalg.norm(c_t)
    # the SPEC normal points from i to j
    d = snap.x[snap.contact_j] - snap.x[snap.contact_i]
    np.testing.assert_allclose(snap.normal, d / np.linalg.norm(d, axis=1)[:, None], atol=1e-9)
    w_ours = {(int(snap.ids[i]) + 1, lab): (snap.wall_force[k], snap.wall_point[k])
              for k, (i, lab) in enumerate(zip(snap.wall_i, snap.wall_label))}
    w_tab = {(int(tables.ids[i]), lab): (tables.wall_force[k], tables.wall_point[k])
             for k, (i, lab) in enumerate(zip(tables.wall_i, tables.wall_label))}
    assert set(w_ours) == set(w_tab)
    for key, (f, c) in w_ours.items():
        assert np.linalg.norm(f - w_tab[key][0]) <= 1e-9 * np.linalg.norm(w_tab[key][0])
        assert np.linalg.norm(c - w_tab[key][1]) <= 1e-9 * np.linalg.norm(w_tab[key][1])
    for name in sg.FORMULAS:
        ref = sg.stress(tables, name)
        np.testing.assert_allclose(sg.stress(snap, name), ref, rtol=0,
                                   atol=1e-9 * np.abs(ref).max(), err_msg=name)


def _raw_rows():
    rows = np.loadtxt(FSTAT, comments="#")
    return rows


def _balance(force_on_first_pair, wall_flip):
    """max over particles of |sum f + m g| / (m g) from the raw .fstat rows under a convention.

    Pair rows: the force f_n n + f_t t acts on the row's first particle (True) or on its second
    (False); every row is used, so each pair contributes its two sides. Wall rows: the force on
    the particle is -(f_n n + f_t t) (wall_flip) or +(...)."""
    rows = _raw_rows()
    snap = sg.read(DATA, density=2650)
    n = snap.n_particles
    i, j = rows[:, 1].astype(int), rows[:, 2].astype(int)
    f = rows[:, 8, None] * rows[:, 10:13] + rows[:, 9, None] * rows[:, 13:16]
    total = np.zeros((n, 3))
    pair = j >= 0
    owner = i[pair] if force_on_first_pair else j[pair]
    np.add.at(total, owner, f[pair])
    np.add.at(total, i[~pair], -f[~pair] if wall_flip else f[~pair])
    mg = snap.mass[:, None] * snap.gravity
    return np.max(np.linalg.norm(total + mg, axis=1) / (snap.mass * 9.81))


def test_force_balance_fixes_the_conventions(snap):
    """The bed is at rest (max |F| = 2.65e-6 m g in LAMMPS): only the source's conventions
    close every particle's balance."""
    assert _balance(True, True) < 1e-5
    assert _balance(False, True) > 1.0          # pair force read as acting on the second one
    assert _balance(True, False) > 1.0          # wall rows not flipped
    a = sg.kinematics(snap, "derived")[0]
    assert np.abs(a).max() < 1e-5 * 9.81


def test_reader_contract(tmp_path):
    frames = check_reader(DATA, tmp_path, n_frames=1, contacts=FSTAT, density=2650)
    assert frames[0].n_contacts == 1224


def _two_frames(tmp_path):
    particles, contacts, walls, t = mf.load_bed()
    d0, f0 = mf.render(particles, contacts, walls, t)
    p2 = particles.copy()
    p2[["vx", "vy", "vz"]] *= 2.0
    c2, w2 = contacts.copy(), walls.copy()
    c2[["fx", "fy", "fz"]] *= 2.0
    w2[["fx", "fy", "fz"]] *= 2.0
    d1, f1 = mf.render(p2, c2, w2, t + 1e-3, order_seed=7)
    (tmp_path / "two.data").write_text(d0 + d1)
    (tmp_path / "two.fstat").write_text(f0 + f1)
    return tmp_path / "two.data", tmp_path / "two.fstat"


def test_two_snapshots(tmp_path, snap):
    data, fstat = _two_frames(tmp_path)
    with sg.open(data, contacts=fstat, **KW) as frames:
        assert len(frames) == 2
        assert frames.data.lines == [1, 602]              # headers found without the rows
        last = frames[1]
        first = frames[0]
    assert last.meta["time"] == pytest.approx(0.6281601155, abs=1e-12)
    np.testing.assert_array_equal(first.contact_force, snap.contact_force)
    a, b = _pair_table(first), _pair_table(last)
    for key in a:
        assert np.linalg.norm(b[key][0] - 2 * a[key][0]) <= 1e-9 * np.linalg.norm(a[key][0])
    np.testing.assert_allclose(last.v, 2 * first.v, rtol=1e-9, atol=1e-20)
    frames = check_reader(data, tmp_path, n_frames=2, contacts=fstat, density=2650)
    assert [f.meta["time"] for f in frames] == [first.meta["time"], last.meta["time"]]


def test_legacy_marker_zero_rebuilds_contact_points(tmp_path, snap):
    particles, contacts, walls, t = mf.load_bed()
    d, f = mf.render(particles, contacts, walls, t, marker=0)
    (tmp_path / "old.data").write_text(d)
    (tmp_path / "old.fstat").write_text(f)
    old = sg.read(tmp_path / "old.data", contacts=tmp_path / "old.fstat", **KW)
    assert "rebuilt" in old.meta["source"]["contact_points"]
    # pair points: x_i + (r_i - overlap/2) n, the canonical rule, to print precision
    np.testing.assert_allclose(old.contact_point, snap.contact_point, rtol=1e-9)
    np.testing.assert_allclose(old.contact_force, snap.contact_force, rtol=0, atol=1e-12)
    # wall points: x + (r - overlap/2) n, half an overlap short of the canonical lever arm
    gap = np.linalg.norm(old.wall_point - old.x[old.wall_i], axis=1)
    r = old.semi[old.wall_i, 0]
    assert np.all(gap < r) and np.all(gap > r - 2.5e-6)


def test_mpi_columns_drop_ghost_rows(tmp_path):
    particles, contacts, walls, t = mf.load_bed()
    ghosts = particles.iloc[:3].copy()
    ghosts["id"] = [10001, 10002, 10003]
    both = __import__("pandas").concat([particles, ghosts], ignore_index=True)
    flags = [(0, 0)] * 600 + [(0, 1), (1, 0), (0, 1)]
    d, f = mf.render(both, contacts, walls, t, mpi_rows=flags)
    (tmp_path / "mpi.data").write_text(d)
    (tmp_path / "mpi.fstat").write_text(f)
    s = sg.read(tmp_path / "mpi.data", contacts=tmp_path / "mpi.fstat", **KW)
    assert s.n_particles == 600 and s.meta["source"]["dropped_ghost_rows"] == 3
    assert s.n_contacts == 1224
    # a contact with a ghost copy cannot be resolved
    lines = (tmp_path / "mpi.fstat").read_text().splitlines()
    k = next(n for n, line in enumerate(lines) if not line.startswith("#")
             and int(line.split()[2]) >= 0)
    fields = lines[k].split()
    fields[2] = "601"
    lines[k] = " ".join(fields)
    (tmp_path / "mpi.fstat").write_text("\n".join(lines) + "\n")
    with pytest.raises(sg.ReadError, match=rf"mpi.fstat, line {k + 1}, column 3: contact of "
                                           rf"particle {fields[1]} with particle 601, an MPI or "
                                           rf"periodic-ghost copy"):
        sg.read(tmp_path / "mpi.data", contacts=tmp_path / "mpi.fstat", **KW)


def test_density_options(tmp_path):
    s = sg.read(DATA, density={0: 2650})
    np.testing.assert_allclose(s.mass, 2650 * 4 / 3 * np.pi * 0.0015 ** 3, rtol=1e-14)
    with pytest.raises(sg.InputError, match=r"run.data: MercuryDPM .data files hold no masses; "
                                            r"pass density="):
        sg.read(DATA)
    with pytest.raises(sg.ReadError, match=r"run.data, line 2, column 14: particle row 0 has "
                                           r"species 0, which density= does not list \(1\)"):
        sg.read(DATA, density={1: 2650})
    with pytest.raises(sg.InputError, match="walls=: MercuryDPM wall contacts are the .fstat rows"):
        sg.read(DATA, contacts=FSTAT, walls=FSTAT, density=2650)


# ---------------------------------------------------------------- malformed corpus
def _copy(tmp_path, data_fn=None, fstat_fn=None):
    d = DATA.read_text().splitlines()
    f = FSTAT.read_text().splitlines()
    d = data_fn(d) if data_fn else d
    f = fstat_fn(f) if fstat_fn else f
    (tmp_path / "run.data").write_text("\n".join(d) + "\n" if d else "")
    (tmp_path / "run.fstat").write_text("\n".join(f) + "\n" if f else "")
    return tmp_path / "run.data", tmp_path / "run.fstat"


def _set(lines, k, col, value):
    fields = lines[k].split()
    fields[col] = value
    lines[k] = " ".join(fields)
    return lines


def _mirror_of(lines, k):
    a = lines[k].split()
    return next(n for n, line in enumerate(lines) if not line.startswith("#")
                and line.split()[1] == a[2] and line.split()[2] == a[1])


def _first_pair(lines):
    return next(n for n, line in enumerate(lines) if not line.startswith("#")
                and int(line.split()[2]) >= 0)


FS = FSTAT.read_text().splitlines()
K = _first_pair(FS)                      # 0-based line of the first pair row
M = _mirror_of(FS, K)

MALFORMED = [
    # (id, data mutation, fstat mutation, expected one-line message)
    ("truncated", lambda L: L[:591], None,
     r"run.data, line 592: snapshot 0 \(t = 0.6271601155\) is truncated: 590 of 600 rows"),
    ("fstat-column-count", None, lambda L: L[:9] + [" ".join(L[9].split()[:15])] + L[10:],
     r"run.fstat, line 10: found 15 fields \(expected 16 fields \(time i j cx cy cz overlap"),
    ("data-column-count", lambda L: L[:4] + [L[4] + " 7"] + L[5:], None,
     r"run.data, line 5: found 15 fields \(expected 14 fields \(x y z vx"),
    ("non-numeric", lambda L: _set(L, 4, 2, "abc"), None,
     r"run.data, line 5, column 3: field 'abc' is not a number \(expected a number in column 3 "
     r"\(z\)\)"),
    ("unknown-index", None, lambda L: _set(L, K, 2, "600"),
     rf"run.fstat, line {K + 1}, column 3: contact row names particle index 600, which is not "
     rf"in snapshot 0 of run.data \(600 particles, indices 0..599\)"),
    ("times-differ", None, lambda L: ["# 0.7 1"] + L[1:],
     r"run.fstat, line 1, column 2: snapshot 0 is at t = 0.7 but snapshot 0 of run.data is at "
     r"t = 0.6271601155"),
    ("unpaired", None, lambda L: L[:M] + L[M + 1:],
     rf"run.fstat, line {K + 1 if K < M else K}: the contact row "
     rf"{FS[K].split()[1]}->{FS[K].split()[2]} has no mirror row"),
    ("mirror-differs", None, lambda L: _set(L, M, 8, "1.5"),
     rf"run.fstat, line {M + 1}: the mirror row of the contact on line {K + 1} has a different "
     rf"f_n"),
    ("three-rows", None, lambda L: L[:K + 1] + [L[K]] + L[K + 1:],
     rf"run.fstat, line {max(K, M) + 2}: the contact of particles "
     rf"{min(int(FS[K].split()[1]), int(FS[K].split()[2]))} and "
     rf"{max(int(FS[K].split()[1]), int(FS[K].split()[2]))} has more than two rows"),
    ("empty-data", lambda L: [], None, r"run.data: the file is empty"),
    ("empty-fstat", None, lambda L: [], r"run.fstat: the file is empty"),
    ("two-comment-lines", None, lambda L: L[1:],
     r"run.fstat, line 1: a snapshot header has 2 '#' lines"),
    ("no-comment-lines", None, lambda L: L[3:],
     r"run.fstat, line 1: does not start with a '#' comment line"),
    ("2d", lambda L: ["600 0.6271601155 -0.001 -0.001 0.031 0.031"] + L[1:], None,
     r"run.data, line 1: this is a 2-D \(format 8\) .data file, which is not supported"),
    ("bad-count", lambda L: ["6x0" + L[0][3:]] + L[1:], None,
     r"run.data, line 1: '6x0 0.6271601155 .*' is not a snapshot header"),
    ("snapshot-count", None, lambda L: L + L,
     r"run.fstat: has 2 snapshots but run.data has 1 \(expected one .fstat snapshot per .data "
     r"snapshot\)"),
    ("bad-marker", None, lambda L: ["# 0.6271601155 7"] + L[1:],
     r"run.fstat, line 1: the contact-point marker '7' is not 0 or 1"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed(tmp_path, case):
    _, dfn, ffn, pattern = case
    data, fstat = _copy(tmp_path, dfn, ffn)
    with pytest.raises(sg.InputError) as info:
        sg.read(data, contacts=fstat, density=2650)
    msg = str(info.value)
    assert "\n" not in msg
    assert re.search(pattern, msg), msg


def test_unpaired_keep_accepts_single_rows(tmp_path):
    data, fstat = _copy(tmp_path, None, lambda L: L[:M] + L[M + 1:])
    s = sg.read(data, contacts=fstat, density=2650, unpaired="keep")
    assert s.n_contacts == 1224 and s.meta["source"]["single_rows"] == 1
    ref = sg.read(DATA, contacts=FSTAT, density=2650)
    np.testing.assert_allclose(sg.stress(s, "bagi"), sg.stress(ref, "bagi"), rtol=1e-12)


@pytest.mark.parametrize("piece", [97, 128, 1009])
def test_index_across_read_pieces(tmp_path, monkeypatch, piece):
    """The frame indexes count newlines piece by piece: any piece size gives the same frames."""
    data, fstat = _two_frames(tmp_path)
    ref = [sg.read(data, contacts=fstat, frame=k, density=2650) for k in (0, 1)]
    monkeypatch.setattr(sg.io.mercury, "PIECE_BYTES", piece)
    with sg.open(data, contacts=fstat, density=2650) as frames:
        assert frames.data.lines == [1, 602]
        assert list(frames.fstat.header_lines) == [1, 1 + 3 + 2 * 1224 + 207]
        for k in (0, 1):
            np.testing.assert_array_equal(frames[k].contact_force, ref[k].contact_force)
            np.testing.assert_array_equal(frames[k].x, ref[k].x)
