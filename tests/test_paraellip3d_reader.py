"""The ParaEllip3d reader on a synthetic, force-consistent ellipsoid assembly written in
ParaEllip3d's layouts (tests/data/paraellip3d): read-back against the source, duplicates across
rank files, both contact-file variants, print precision, the reader contract and malformed
files."""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from reader_contract import check_reader

HERE = Path(__file__).resolve().parent
FIX = HERE / "data" / "paraellip3d"
PARTICLES = FIX / "deposit_particle_003"
CONTACTS = [FIX / "deposit_contact_003.p00000", FIX / "deposit_contact_003.p00001"]
BOUNDARY = FIX / "deposit_bdrycntc_003"

_spec = importlib.util.spec_from_file_location("paraellip3d_fixture",
                                               FIX / "make_paraellip3d_fixture.py")
pf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pf)


@pytest.fixture(scope="module")
def built():
    return pf.build()


@pytest.fixture(scope="module")
def source(built):
    return pf.source_snapshot(built)


@pytest.fixture(scope="module")
def snap():
    return sg.read(PARTICLES, contacts=CONTACTS, walls=BOUNDARY)


def _by_id(s):
    return np.argsort(s.ids)


def _pairs(s):
    """{(lo, hi): (force on lo, contact point)}."""
    i, j = s.ids[s.contact_i], s.ids[s.contact_j]
    f = np.where((i < j)[:, None], s.contact_force, -s.contact_force)
    return {(min(a, b), max(a, b)): (f[k], s.contact_point[k]) for k, (a, b) in enumerate(zip(i, j))}


def _walls(s):
    return {(int(s.ids[i]), int(w)): (s.wall_force[k], s.wall_point[k])
            for k, (i, w) in enumerate(zip(s.wall_i, s.wall_label))}


def _same_as_source(s, src, tol=1e-12, force_tol=None):
    force_tol = tol if force_tol is None else force_tol
    a, b = _by_id(s), _by_id(src)
    np.testing.assert_array_equal(s.ids[a], src.ids[b])
    scale = np.abs(src.x).max()
    np.testing.assert_allclose(s.x[a], src.x[b], rtol=0, atol=tol * scale)
    np.testing.assert_allclose(s.semi[a], src.semi[b], rtol=tol)
    np.testing.assert_allclose(s.rot[a], src.rot[b], rtol=0, atol=max(tol, 1e-15) * 10)
    np.testing.assert_allclose(s.mass[a], src.mass[b], rtol=3 * tol)
    np.testing.assert_allclose(s.v[a], src.v[b], rtol=0, atol=tol * np.abs(src.v).max())
    np.testing.assert_allclose(s.w[a], src.w[b], rtol=0, atol=tol * np.abs(src.w).max())
    ours, theirs = _pairs(s), _pairs(src)
    assert set(ours) == set(theirs)
    for key, (f, c) in ours.items():
        assert np.linalg.norm(f - theirs[key][0]) <= force_tol * np.linalg.norm(theirs[key][0])
        assert np.linalg.norm(c - theirs[key][1]) <= tol * scale
    wo, wt = _walls(s), _walls(src)
    assert set(wo) == set(wt)
    for key, (f, c) in wo.items():
        assert np.linalg.norm(f - wt[key][0]) <= force_tol * np.linalg.norm(wt[key][0])
        assert np.linalg.norm(c - wt[key][1]) <= tol * scale


def test_registered_and_sniffed():
    assert "paraellip3d" in sg.formats()
    with sg.open(PARTICLES) as frames:
        assert type(frames).format_name == "paraellip3d" and len(frames) == 1
    assert not sg.io.paraellip3d.sniff_particles(CONTACTS[0].read_bytes()[:4096], CONTACTS[0])


def test_reads_back_the_source(snap, source):
    assert (snap.n_particles, snap.n_contacts, snap.n_wall_contacts) == (48, 104, 28)
    assert not snap.is_sphere and snap.meta["walls"] is True
    _same_as_source(snap, source)
    np.testing.assert_allclose(snap.mass, 2650 * 4 / 3 * np.pi * snap.semi.prod(axis=1),
                               rtol=1e-15)
    # the data accelerations from F and M equal those derived from the contacts
    a_der, dw_der, _ = sg.kinematics(snap, "derived")
    np.testing.assert_allclose(snap.data_acceleration, a_der, rtol=0, atol=1e-12 * np.abs(a_der).max())
    np.testing.assert_allclose(snap.data_angular_acceleration, dw_der, rtol=0, atol=1e-10 * np.abs(dw_der).max())
    for name in sg.FORMULAS:
        ref = sg.stress(source, name)
        for kin in ("derived", "data"):
            np.testing.assert_allclose(sg.stress(snap, name, kinematics=kin), ref, rtol=0,
                                       atol=1e-12 * np.abs(ref).max(), err_msg=f"{name} {kin}")
    # the SPEC normal points from i to j
    d = snap.x[snap.contact_j] - snap.x[snap.contact_i]
    assert np.all(np.einsum("ij,ij->i", snap.normal, d) > 0)


def test_duplicates_removed_in_any_layout(tmp_path, snap, built):
    assert snap.meta["source"]["contact_rows"] == 116
    assert snap.meta["source"]["duplicates_removed"] == 12
    particles, contacts, _ = built
    rank0, rank1 = pf.rank_rows(particles, contacts)
    assert sum(s for _, s in rank1) > 0            # some duplicates are swapped
    # both blocks concatenated in one file
    one = tmp_path / "one"
    one.write_text(CONTACTS[0].read_text() + CONTACTS[1].read_text())
    # GranularSim's headerless layout, all ranks in one file
    csv = tmp_path / "granularsim.csv"
    csv.write_text(pf.render_contacts(particles, contacts, rank0 + rank1, header=False))
    for path in (one, csv):
        s = sg.read(PARTICLES, contacts=path, walls=BOUNDARY)
        assert s.meta["source"]["duplicates_removed"] == 12
        np.testing.assert_array_equal(s.contact_force, snap.contact_force)
        np.testing.assert_array_equal(s.contact_point, snap.contact_point)


def _contact_rows():
    rows = [np.loadtxt(p, skiprows=2) for p in CONTACTS]
    return np.concatenate(rows)


def _balance(on_first, boundary_reversed):
    """max |F_file - (sum of contact forces + m g)| / |F_file| under a convention, from the raw
    rows (duplicates removed by pair)."""
    s = sg.read(PARTICLES)                     # particles only
    rows = _contact_rows()
    key = np.sort(rows[:, :2], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    rows = rows[np.sort(first)]
    pos = {int(i): k for k, i in enumerate(s.ids)}
    r1 = np.array([pos[int(i)] for i in rows[:, 0]])
    r2 = np.array([pos[int(i)] for i in rows[:, 1]])
    f = rows[:, 20:23] + rows[:, 23:26]
    total = s.mass[:, None] * s.gravity
    np.add.at(total, r1, f if on_first else -f)
    np.add.at(total, r2, -f if on_first else f)
    w = sg.read(PARTICLES, walls=BOUNDARY)
    fw = w.wall_force if boundary_reversed else -w.wall_force      # reader gives -(normal + tangt)
    np.add.at(total, w.wall_i, fw)
    F = np.loadtxt(PARTICLES, skiprows=2, max_rows=48)[:, 23:26]
    return np.abs(F - total).max() / np.abs(F).max()


def test_force_balance_agrees_with_the_convention():
    """F in the particle file is the total force. With 'normal + tangt on ptcl_1' and
    '-(normal + tangt) on the particle' for boundaries it closes to round-off; the alternatives
    do not. (The files follow the convention read in the source, so this checks consistency.)"""
    assert _balance(True, True) < 1e-13
    assert _balance(False, True) > 0.1
    assert _balance(True, False) > 0.1


def test_print_precision_opred6(tmp_path, built, source):
    particles, contacts, boundary = built
    rank0, rank1 = pf.rank_rows(particles, contacts)
    kw = {"owid": 15, "prec": 6}
    (tmp_path / "p").write_text(pf.render_particles(particles, **kw))
    (tmp_path / "c0").write_text(pf.render_contacts(particles, contacts, rank0, **kw))
    (tmp_path / "c1").write_text(pf.render_contacts(particles, contacts, rank1, **kw))
    (tmp_path / "b").write_text(pf.render_boundary(boundary, **kw))
    assert len((tmp_path / "p").read_text().splitlines()[2].split()[2]) == 12   # 1.234567e-03
    s = sg.read(tmp_path / "p", contacts=[tmp_path / "c0", tmp_path / "c1"],
                walls=tmp_path / "b")
    assert 1e-8 < s.meta["source"]["max_orthonormality_correction"] < 1e-5
    rot = s.rot
    np.testing.assert_allclose(np.einsum("nji,njk->nik", rot, rot), np.broadcast_to(
        np.eye(3), rot.shape), atol=1e-14)
    _same_as_source(s, source, tol=2e-6, force_tol=2e-6)
    for name in sg.FORMULAS:
        ref = sg.stress(source, name)
        np.testing.assert_allclose(sg.stress(s, name, kinematics="derived"), ref, rtol=0,
                                   atol=1e-5 * np.abs(ref).max(), err_msg=name)


def test_left_handed_axes_and_old_ellip3d_layout(tmp_path, built, source):
    particles, _, _ = built
    (tmp_path / "lh").write_text(pf.render_particles(particles, left_handed=[0, 5, 7]))
    s = sg.read(tmp_path / "lh", format="paraellip3d")
    assert s.meta["source"]["left_handed_axes_reversed"] == 3
    np.testing.assert_allclose(s.rot[_by_id(s)], source.rot[_by_id(source)], atol=1e-14)
    lines = PARTICLES.read_text().splitlines(keepends=True)
    n = lines[0].split()[0]
    old = tmp_path / "ellip3d"
    old.write_text(f"{n} 1\n 4.0e-03 4.0e-03 3.0e-03 8.0e-03 8.0e-03 6.0e-03\n"
                   + "".join(lines[1:]))
    s2 = sg.read(old, contacts=CONTACTS, walls=BOUNDARY)
    np.testing.assert_allclose(s2.meta["domain"][0], [0, 0, 0], atol=1e-18)
    np.testing.assert_allclose(s2.meta["domain"][1], [8e-3, 8e-3, 6e-3])
    np.testing.assert_array_equal(s2.contact_force, sg.read(PARTICLES, contacts=CONTACTS).contact_force)


def test_options(tmp_path, snap):
    s = sg.read(PARTICLES, contacts=CONTACTS, walls=BOUNDARY, specific_gravity=2.5)
    np.testing.assert_allclose(s.mass, snap.mass * 2.5 / 2.65, rtol=1e-15)
    plane = sg.read(PARTICLES, walls=BOUNDARY, wall_point="plane")
    raw = {}
    for line in BOUNDARY.read_text().splitlines():
        vals = line.split()
        if len(vals) == 10 and vals[0] != "pos_x":
            raw.setdefault("pos", []).append([float(v) for v in vals[:3]])
    np.testing.assert_allclose(np.sort(plane.wall_point, axis=0), np.sort(np.array(raw["pos"]),
                                                                      axis=0))
    assert plane.meta["source"]["wall_point"] == "plane"
    no_f = sg.read(PARTICLES, total_force=False)
    assert no_f.data_acceleration is None and no_f.data_angular_acceleration is None
    with pytest.raises(sg.InputError, match="duplicates: got 'x', expected 'check' or 'first'"):
        sg.read(PARTICLES, duplicates="x")
    with pytest.raises(sg.InputError, match=r"wall_point: got 'mid'"):
        sg.read(PARTICLES, wall_point="mid")
    with pytest.raises(sg.InputError, match=r"nofile: no such file"):
        sg.read(PARTICLES, contacts=[CONTACTS[0], tmp_path / "nofile"])


def test_reader_contract(tmp_path):
    frames = check_reader(PARTICLES, tmp_path, n_frames=1, contacts=CONTACTS, walls=BOUNDARY)
    assert frames[0].n_contacts == 104


# ---------------------------------------------------------------- malformed corpus
def _write(tmp_path, particles=None, contacts=None, boundary=None):
    """Copies of the fixture with mutated line lists; returns read() keyword arguments."""
    out = {}
    for name, src, fn in (("p", PARTICLES, particles), ("c", CONTACTS[0], contacts),
                          ("b", BOUNDARY, boundary)):
        lines = src.read_text().splitlines()
        lines = fn(lines) if fn else lines
        (tmp_path / src.name).write_text("\n".join(lines) + "\n" if lines else "")
        out[name] = tmp_path / src.name
    return out["p"], [out["c"], CONTACTS[1]], out["b"]


def _set(lines, k, col, value):
    f = lines[k].split()
    f[col] = value
    lines[k] = " ".join(f)
    return lines


def _swap_force_of_duplicate(lines):
    """Change the force of a contact that rank 1 also writes."""
    other = {tuple(sorted(l.split()[:2])) for l in CONTACTS[1].read_text().splitlines()[2:]}
    k = next(n for n in range(2, len(lines)) if tuple(sorted(lines[n].split()[:2])) in other)
    return _set(lines, k, 20, "9.9e-03"), k


DUP_LINE = _swap_force_of_duplicate(CONTACTS[0].read_text().splitlines())[1]
C0 = CONTACTS[0].read_text().splitlines()

MALFORMED = [
    ("empty-particles", dict(particles=lambda L: []),
     r"deposit_particle_003: the file is empty"),
    ("header-words", dict(particles=lambda L: L[:1] + [" ".join(L[1].split()[:28])] + L[2:]),
     r"deposit_particle_003, line 2: the header line has 28 words \(expected 29 words: id type"),
    ("truncated-at-eof", dict(particles=lambda L: L[:40]),
     r"deposit_particle_003, line 41: the particle rows are truncated: 38 of 48"),
    ("truncated-before-gradation", dict(particles=lambda L: L[:20] + L[30:]),
     r"deposit_particle_003, line 41: the particle rows end after 38 of 48 \(line 41 is "
     r"empty\) \(expected 48 rows of 29 fields, then the gradation\)"),
    ("non-numeric", dict(particles=lambda L: _set(L, 6, 5, "x0")),
     r"deposit_particle_003, line 7, column 6: field 'x0' is not a number \(expected a number in "
     r"column 6 \(position_x\)\)"),
    ("not-orthonormal", dict(particles=lambda L: _set(L, 4, 8, "0.3")),
     r"deposit_particle_003, line 5, column 9: the axis direction angles of particle \d+ do not "
     r"give orthonormal axes"),
    ("contact-columns", dict(contacts=lambda L: L[:5] + [" ".join(L[5].split()[:27])] + L[6:]),
     r"deposit_contact_003.p00000, line 6: found 27 fields \(expected 28 fields \(ptcl_1 ptcl_2"),
    ("contact-count", dict(contacts=lambda L: ["57"] + L[1:]),
     r"deposit_contact_003.p00000, line 1: the count line says 57 contacts but 58 rows follow"),
    ("unknown-particle", dict(contacts=lambda L: _set(L, 3, 1, "99999")),
     r"deposit_contact_003.p00000, line 4, column 2: the contact names particle 99999, which is "
     r"not in the particle file deposit_particle_003"),
    ("duplicate-disagrees", dict(contacts=lambda L: _swap_force_of_duplicate(L)[0]),
     rf"deposit_contact_003.p00001, line \d+: the contact \d+-\d+ is written twice with different "
     rf"forces or points \(first at deposit_contact_003.p00000, line {DUP_LINE + 1}\)"),
    ("midpoint", dict(contacts=lambda L: _set(L, 2, 17, "5.0e-03")),
     r"deposit_contact_003.p00000, line 3, column 18: contact_x, contact_y, contact_z is not the "
     r"midpoint of point1 and point2"),
    ("empty-contacts", dict(contacts=lambda L: []),
     r"deposit_contact_003.p00000: the file is empty"),
    ("boundary-outside", dict(boundary=lambda L: _set(L, 3, 1, "2.5e-02")),
     r"deposit_bdrycntc_003, line 4, column 1: the contact point of boundary 1 lies inside no "
     r"particle of deposit_particle_003"),
    ("boundary-resultant", dict(boundary=lambda L: _set(L, 3, 3, "-9.0e-03")),
     r"deposit_bdrycntc_003, line 16: the resultant row of boundary 1 is not the sum of its 12 "
     r"rows"),
    ("boundary-count", dict(boundary=lambda L: L[:1] + ["x"] + L[2:]),
     r"deposit_bdrycntc_003, line 2: 'x' is not the contact count"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed(tmp_path, case):
    _, mutation, pattern = case
    p, c, b = _write(tmp_path, **mutation)
    with pytest.raises(sg.InputError) as info:
        sg.read(p, contacts=c, walls=b, format="paraellip3d")
    msg = str(info.value)
    assert "\n" not in msg
    assert re.search(pattern, msg), msg


@pytest.mark.parametrize("piece", [61, 64, 997])
def test_line_index_across_read_pieces(monkeypatch, snap, piece):
    monkeypatch.setattr(sg.io.paraellip3d, "PIECE_BYTES", piece)
    s = sg.read(PARTICLES, contacts=CONTACTS, walls=BOUNDARY)
    np.testing.assert_array_equal(s.x, snap.x)
    np.testing.assert_array_equal(s.contact_force, snap.contact_force)
