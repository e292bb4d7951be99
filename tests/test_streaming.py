"""A frame streamed in chunks of contacts gives bitwise the field of the whole frame, reads its
contact file piece by piece (counted), and splits rows at any byte."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from stressgrid.io import _text

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
A, P, W = BED / "bed.atoms.dump", BED / "bed.pairs.dump", BED / "bed.walls.dump"


@pytest.fixture(scope="module")
def whole():
    return sg.read(A, contacts=P, walls=W)


@pytest.mark.parametrize("rows", [1, 7, 50, 333, 1224, 10 ** 6])
def test_lammps_stream_is_bitwise_the_whole_frame(whole, rows):
    with sg.open(A, contacts=P, walls=W) as reader:
        stream = reader.stream(chunk_rows=rows)
        fields = sg.grid_stress(stream, formulas="all", shape=(3, 3, 4))
        ref = sg.grid_stress(whole, formulas="all", shape=(3, 3, 4))
        for name in sg.FORMULAS:              # derived kinematics included (De Saxcé, Nicot)
            assert np.array_equal(fields[name].sigma, ref[name].sigma)
            assert np.array_equal(fields[name].count, ref[name].count)
        passes = stream.chunks_read
        assert sg.compare(stream).equals(sg.compare(whole))
        assert np.array_equal(sg.stress(stream, "bagi"), sg.stress(whole, "bagi"))
    # one pass over the file per call, in pieces of about `rows` contacts (at least 256 bytes)
    per_pass = passes
    assert per_pass >= min(whole.n_contacts, math.ceil(whole.n_contacts / max(rows, 2)) // 2)
    if rows >= whole.n_contacts:
        assert per_pass == 1


LIG = Path(__file__).resolve().parents[1] / "data" / "liggghts_bed"
LIG_KW = dict(format="liggghts", contacts=LIG / "bed.pairs.dump", walls=LIG / "bed.walls.dump",
              input=LIG / "in.bed")


@pytest.mark.parametrize("rows", [1, 30, 10 ** 6])
def test_liggghts_stream_is_bitwise_the_whole_frame(rows):
    whole = sg.read(LIG / "bed.atoms.dump", **LIG_KW)
    with sg.open(LIG / "bed.atoms.dump", **LIG_KW) as reader:
        stream = reader.stream(chunk_rows=rows)
        fields = sg.grid_stress(stream, formulas="all", shape=(2, 2, 3))
    ref = sg.grid_stress(whole, formulas="all", shape=(2, 2, 3))
    for name in sg.FORMULAS:
        assert np.array_equal(fields[name].sigma, ref[name].sigma)
    assert (stream.chunks_read == 1) == (rows >= whole.n_contacts)


def test_stream_holds_one_chunk_of_contacts(whole):
    with sg.open(A, contacts=P, walls=W) as reader:
        stream = reader.stream(chunk_rows=100)
        sizes = [c.n_contacts for c in stream.chunks()]
    assert stream.base.n_contacts == 0 and stream.base.n_wall_contacts == whole.n_wall_contacts
    assert sum(sizes) == whole.n_contacts and len(sizes) >= 8 and max(sizes) < 300


def test_generic_stream_of_a_table_reader(whole):
    with sg.open(BED / "particles.csv", contacts=BED / "contacts.csv",
                 walls=BED / "walls.csv") as reader:
        snap = reader[0]
        stream = reader.stream(chunk_rows=97)
        a = sg.grid_stress(stream, "bagi", (2, 2, 2))
    assert stream.chunks_read == math.ceil(snap.n_contacts / 97)
    assert np.array_equal(a.sigma, sg.grid_stress(snap, "bagi", (2, 2, 2)).sigma)


@pytest.mark.parametrize("piece", [1, 2, 3, 17, 64, 255, 1000, 1 << 20])
def test_pieces_split_rows_at_any_byte(tmp_path, piece):
    rng = np.random.default_rng(piece)
    vals = rng.normal(size=(40, 5))
    lines = []
    for k, row in enumerate(vals):
        text = " ".join("%.17g" % v for v in row)
        lines.append(text + (" " if k % 3 else ""))     # mixed layouts force the pandas path
    p = tmp_path / "block.txt"
    p.write_bytes(("\n".join(lines) + "\n").encode())
    size = p.stat().st_size
    got = np.concatenate([b for _, b in _text._pieces(p, 0, size, 5, 40, 0, 1, None,
                                                      piece_bytes=piece)])
    np.testing.assert_array_equal(got, vals)
    with pytest.raises(sg.ReadError, match="truncated: 40 of 41 rows"):
        list(_text._pieces(p, 0, size, 5, 41, 0, 1, None, piece_bytes=piece))


def test_a_bad_chunk_names_the_contact_file(tmp_path):
    text = P.read_text().splitlines()
    fields = text[700].split()
    fields[2] = "99999"                  # an atom that is not in the atoms frame
    text[700] = " ".join(fields)
    bad = tmp_path / "bad.pairs.dump"
    bad.write_text("\n".join(text) + "\n")
    with sg.open(A, contacts=bad, walls=W) as reader:
        stream = reader.stream(chunk_rows=50)
        with pytest.raises(sg.InputError, match="bad.pairs.dump.*99999"):
            sg.grid_stress(stream, "bagi", (2, 2, 2))


def test_chunk_rows_must_be_positive():
    with sg.open(A, contacts=P, walls=W) as reader, pytest.raises(sg.InputError,
                                                                  match="chunk_rows"):
        reader.stream(chunk_rows=0)
