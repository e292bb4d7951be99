"""Contacts in fixed blocks, summed in a fixed tree: every path (one pass, chunks of a stream,
threads, MPI ranks) gives the same bits, and the spatial reordering of shuffled blocks changes
nothing but round-off."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from stressgrid import blocks, sums
from stressgrid.blocks import Tree
from mpirun import MPIEXEC, needs_mpi

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
A, P, W = BED / "bed.atoms.dump", BED / "bed.pairs.dump", BED / "bed.walls.dump"
SCRIPT = Path(__file__).with_name("mpi") / "split_frame.py"
ROWS = 100                                   # 1224 contacts: 13 blocks, the last of 24


@pytest.fixture
def small_blocks(monkeypatch):
    monkeypatch.setattr(blocks, "BLOCK_ROWS", ROWS)
    monkeypatch.setattr(sums, "SORT_MIN_ROWS", 32)
    monkeypatch.setattr(sums, "FAR_SPACINGS", 0.5)     # a small bed: judged as a big one


def _binomial(trees):
    """reduce_tree's pattern of merges over ranks, without MPI."""
    step = 1
    while step < len(trees):
        for r in range(0, len(trees), 2 * step):
            if r + step < len(trees):
                trees[r].extend(trees[r + step])
        step *= 2
    return trees[0].total()


def test_the_tree_gives_the_same_bits_for_any_split_into_runs():
    rng = np.random.default_rng(4)
    values = [rng.normal(size=6) * 10.0 ** rng.integers(-9, 9, size=6) for _ in range(40)]
    for n in range(1, 41):
        one = Tree()
        for k in range(n):
            one.add(k, [values[k].copy()])
        want = one.total()[0]
        assert np.allclose(want, np.sum(values[:n], axis=0), rtol=1e-12, atol=0)
        for _ in range(6):
            ranks = int(rng.integers(1, 6))
            edges = [n * r // ranks for r in range(ranks + 1)]
            trees = []
            for r in range(ranks):
                t = Tree()
                for k in range(edges[r], edges[r + 1]):
                    t.add(k, [values[k].copy()])
                trees.append(t)
            got = _binomial(trees)[0]
            assert got.tobytes() == want.tobytes(), (n, ranks)
    # a plain left-to-right sum is a different order: the tree is not that
    seq = np.zeros(6)
    for v in values:
        seq = seq + v
    assert not np.array_equal(seq, one.total()[0])


def test_a_tree_refuses_a_gap():
    t = Tree()
    t.add(0, [np.zeros(2)])
    with pytest.raises(ValueError, match="does not follow"):
        t.add(2, [np.zeros(2)])


def _shuffled_pairs(tmp_path, seed=3):
    """The bed's pair dump with its rows in random order (as after LAMMPS atom sorting)."""
    lines = P.read_text().splitlines(keepends=True)
    at = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ENTRIES")) + 1
    rows = lines[at:]
    order = np.random.default_rng(seed).permutation(len(rows))
    out = tmp_path / "shuffled.pairs.dump"
    out.write_text("".join(lines[:at] + [rows[k] for k in order]))
    return out


def _fields(snap_or_stream, shape=(3, 3, 4), **kw):
    fields = sg.grid_stress(snap_or_stream, shape=shape, formulas="all", **kw)
    return {n: f.sigma for n, f in fields.items()}


def test_shuffled_blocks_are_reordered_and_agree_with_one_plain_pass(tmp_path, monkeypatch):
    pairs = _shuffled_pairs(tmp_path)
    snap = sg.read(A, contacts=pairs, walls=W)
    plain = _fields(snap)                              # one block, not reordered (small)
    monkeypatch.setattr(blocks, "BLOCK_ROWS", ROWS)
    monkeypatch.setattr(sums, "SORT_MIN_ROWS", 32)
    monkeypatch.setattr(sums, "FAR_SPACINGS", 0.5)     # a small bed: judged as a big one
    fresh = sg.read(A, contacts=pairs, walls=W)
    got = _fields(fresh)
    prepared = sums._whole_blocks(fresh)
    assert len(prepared) == 13 and sum(p[1] for p in prepared) >= 10
    for name in sg.FORMULAS:
        scale = np.abs(plain[name]).max()
        assert np.allclose(got[name], plain[name], rtol=1e-11, atol=1e-12 * scale), name
    # the reordered block holds the same contacts: renumbered rows, same forces
    _, _, blk, original, _ = next(p for p in prepared if p[1])
    order, rank = sums._morton(fresh)
    assert sorted(map(tuple, np.column_stack([order[blk.contact_i], order[blk.contact_j]]))) == \
        sorted(map(tuple, np.column_stack([original.contact_i, original.contact_j])))
    assert np.isclose(blk.contact_force.sum(), original.contact_force.sum(), rtol=1e-12)


def _lattice(side, shuffle):
    """side³ spheres on a cubic lattice, each in contact with its 6 neighbours; in lattice
    order, or with particle rows, ids and contact rows in random order."""
    rng = np.random.default_rng(1)
    idx = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    n = len(idx)
    x = idx + rng.uniform(-0.05, 0.05, (n, 3))
    flat = np.arange(n).reshape(side, side, side)
    pairs = [(np.take(flat, np.arange(side - 1), axis=a).ravel(),
              np.take(flat, np.arange(1, side), axis=a).ravel()) for a in range(3)]
    i = np.concatenate([p[0] for p in pairs])
    j = np.concatenate([p[1] for p in pairs])
    f = rng.normal(size=(len(i), 3))
    ids, prow, crow = np.arange(n) + 1, np.arange(n), np.arange(len(i))
    if shuffle:
        ids, prow, crow = rng.permutation(n) + 1, rng.permutation(n), rng.permutation(len(i))
    mid = 0.5 * (x[i] + x[j])
    particles = {"id": ids[prow], "x": x[prow, 0], "y": x[prow, 1], "z": x[prow, 2],
                 "radius": np.full(n, 0.55), "mass": np.ones(n)}
    contacts = {"i": ids[i][crow], "j": ids[j][crow], "cx": mid[crow, 0], "cy": mid[crow, 1],
                "cz": mid[crow, 2], "fx": f[crow, 0], "fy": f[crow, 1], "fz": f[crow, 2]}
    return sg.Snapshot(particles, contacts)


def test_only_scattered_big_blocks_are_reordered():
    ordered, shuffled = _lattice(42, False), _lattice(42, True)    # 218,694 contacts
    assert shuffled.n_contacts > sums.SORT_MIN_ROWS
    assert [p[1] for p in sums._whole_blocks(ordered)] == [False]
    assert [p[1] for p in sums._whole_blocks(shuffled)] == [True]
    a = sg.grid_stress(ordered, "bagi", (7, 7, 7)).sigma
    b = sg.grid_stress(shuffled, "bagi", (7, 7, 7)).sigma
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(a).max())


@pytest.mark.parametrize("rows", [1, 37, ROWS, 250, 10 ** 6])
def test_streams_threads_and_blocks_give_the_same_bits(tmp_path, small_blocks, rows):
    pairs = _shuffled_pairs(tmp_path)
    whole = _fields(sg.read(A, contacts=pairs, walls=W))
    with sg.open(A, contacts=pairs, walls=W) as reader:
        stream = reader.stream(chunk_rows=rows)
        streamed = _fields(stream)
    with sg.threads(1):
        one_thread = _fields(sg.read(A, contacts=pairs, walls=W))
    h5 = tmp_path / "bed.h5"
    sg.write(h5, sg.read(A, contacts=pairs, walls=W))
    with sg.open(h5) as reader:                     # the generic stream: slices of the frame
        sliced = _fields(reader.stream(chunk_rows=rows))
    for name in sg.FORMULAS:
        for other in (streamed, one_thread, sliced):
            assert other[name].tobytes() == whole[name].tobytes(), name


def test_a_stream_in_good_order_holds_pieces_and_a_scattered_one_whole_blocks(
        tmp_path, monkeypatch):
    monkeypatch.setattr(blocks, "BLOCK_ROWS", ROWS)
    monkeypatch.setattr(sums, "SORT_MIN_ROWS", 32)
    joined = []
    real = sums.concat
    monkeypatch.setattr(sums, "concat", lambda pieces: joined.append(len(pieces)) or
                        real(pieces))
    with sg.open(A, contacts=P, walls=W) as reader:          # neighbour-list order
        ordered = _fields(reader.stream(chunk_rows=37))
    assert joined == []                                      # never more than a piece held
    assert all(v.tobytes() == w.tobytes() for v, w in zip(
        ordered.values(), _fields(sg.read(A, contacts=P, walls=W)).values()))
    monkeypatch.setattr(sums, "FAR_SPACINGS", 0.5)          # judged as a big bed
    with sg.open(A, contacts=_shuffled_pairs(tmp_path), walls=W) as reader:
        _fields(reader.stream(chunk_rows=37))
    assert len(joined) == 12 and max(joined) == 4    # 100 rows from chunks of 37; the last
    #                                                 block (24 rows) is too short to reorder


def _mpi(ranks, out, pairs=P, files=(A, W), extra=(), rows=ROWS):
    env = dict(os.environ, STRESSGRID_BLOCK_ROWS=str(rows), NUMBA_NUM_THREADS="1")
    return subprocess.run([str(MPIEXEC), "-n", str(ranks), sys.executable, "-m", "mpi4py",
                           str(SCRIPT), str(files[0]), str(pairs), str(files[1]), str(out),
                           *map(str, extra)], capture_output=True, timeout=300, env=env)


LIG = Path(__file__).resolve().parents[1] / "data" / "liggghts_bed"


@needs_mpi
def test_a_liggghts_dump_split_by_bytes_over_1_2_3_ranks_gives_the_same_bits(tmp_path,
                                                                               monkeypatch):
    monkeypatch.setattr(blocks, "BLOCK_ROWS", 50)          # 577 contacts: 12 blocks
    monkeypatch.setattr(sums, "SORT_MIN_ROWS", 32)
    monkeypatch.setattr(sums, "FAR_SPACINGS", 0.5)
    kw = dict(format="liggghts", contacts=LIG / "bed.pairs.dump", walls=LIG / "bed.walls.dump",
              input=LIG / "in.bed")
    serial = _fields(sg.read(LIG / "bed.atoms.dump", **kw))
    for ranks in (1, 2, 3):
        out = tmp_path / f"lig{ranks}.npz"
        r = _mpi(ranks, out, LIG / "bed.pairs.dump", (LIG / "bed.atoms.dump",
                 LIG / "bed.walls.dump"), ("liggghts", LIG / "in.bed"), rows=50)
        assert r.returncode == 0, r.stderr.decode()
        got = np.load(out)
        assert bool(got["byte_split"])                      # each rank read its own bytes
        for name in sg.FORMULAS:
            assert got[f"stream_{name}"].tobytes() == serial[name].tobytes(), (ranks, name)


@needs_mpi
def test_a_frame_split_over_1_2_3_ranks_gives_the_same_bits(tmp_path, small_blocks):
    pairs = _shuffled_pairs(tmp_path)
    serial = _fields(sg.read(A, contacts=pairs, walls=W))
    for ranks in (1, 2, 3):
        out = tmp_path / f"split{ranks}.npz"
        r = _mpi(ranks, out, pairs)
        assert r.returncode == 0, r.stderr.decode()
        got = np.load(out)
        for name in sg.FORMULAS:
            assert got[f"stream_{name}"].tobytes() == serial[name].tobytes(), (ranks, name)
            assert got[f"snapshot_{name}"].tobytes() == serial[name].tobytes(), (ranks, name)


@needs_mpi
def test_a_bad_row_on_one_rank_ends_every_rank_with_its_message(tmp_path):
    lines = P.read_text().splitlines(keepends=True)
    bad_at = len(lines) - 40                          # in the last rank's bytes
    fields = lines[bad_at].split()
    fields[1] = "99999"                               # an atom id that is not in the atoms dump
    lines[bad_at] = " ".join(fields) + "\n"
    pairs = tmp_path / "bad.pairs.dump"
    pairs.write_text("".join(lines))
    r = _mpi(3, tmp_path / "never.npz", pairs)
    err = r.stderr.decode()
    assert r.returncode == 1, err
    assert "99999" in err and err.count("error:") == 1
    assert not (tmp_path / "never.npz").exists()


def test_block_offsets_find_every_block_start(tmp_path):
    from stressgrid.io import _text

    class OneRank:
        def Get_rank(self):
            return 0

        def Get_size(self):
            return 1

        def allgather(self, x):
            return [x]

        def exscan(self, x):
            return None

    text = "".join(f"{k} {k * k}\n" for k in range(1000))
    path = tmp_path / "rows.txt"
    path.write_text(text)
    offsets = _text.block_offsets(path, 0, len(text), 1000, 64, OneRank())
    starts = np.cumsum([0] + [len(f"{k} {k * k}\n") for k in range(1000)])
    assert offsets == [int(starts[b * 64]) for b in range(16)] + [len(text)]
    with pytest.raises(sg.ReadError, match="truncated"):
        _text.block_offsets(path, 0, len(text), 2000, 64, OneRank())


@needs_mpi
def test_cli_grid_under_mpiexec_writes_the_serial_csv(tmp_path):
    exe = str(Path(sys.executable).with_name("stressgrid"))
    pairs = _shuffled_pairs(tmp_path)
    env = dict(os.environ, STRESSGRID_BLOCK_ROWS=str(ROWS), NUMBA_NUM_THREADS="1")
    base = ["grid", str(A), "--contacts", str(pairs), "--walls", str(W), "--shape", "3x3x4",
            "--formula", "nicot2"]
    outs = []
    for label, pre in (("serial", []), ("mpi2", [str(MPIEXEC), "-n", "2"]),
                       ("mpi3", [str(MPIEXEC), "-n", "3"])):
        out = tmp_path / f"{label}.csv"
        r = subprocess.run(pre + [exe, *base, "-o", str(out)], capture_output=True,
                           timeout=300, env=env)
        assert r.returncode == 0, r.stderr.decode()
        assert r.stdout.decode().count("whole-region check") == 1     # rank 0 reports
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] == outs[2]


def test_one_pass_gives_the_field_and_its_whole_region(tmp_path):
    snap = sg.read(A, contacts=P, walls=W)
    for name in ("bagi", "weber", "nicot2"):
        field = sg.grid_stress(snap, name, (3, 3, 4), whole=True)
        box = sg.Box(field.grid.lo, field.grid.hi)
        assert field.whole.tobytes() == sg.stress(snap, name, region=box).tobytes()
    with sg.open(A, contacts=P, walls=W) as reader:
        stream = reader.stream(chunk_rows=200)
        field = sg.grid_stress(stream, "weber", (3, 3, 4), whole=True)
        read_once = stream.chunks_read
        assert field.whole.tobytes() == sg.stress(stream, "weber", region=box).tobytes()
        assert stream.chunks_read == 2 * read_once           # stress read it again
    many = sg.partial_sums(snap, [sg.Grid(box.lo, box.hi, (2, 2, 2)), box])
    cells = many[0].sigma("bagi") * many[0].cell_volume[:, None, None]
    assert np.allclose(cells.sum(axis=0), many[1].sigma("bagi")[0] * box.volume, rtol=1e-12,
                       atol=1e-18)
    assert many[0].scalars[:, 0].sum() == many[1].scalars[0, 0] == snap.n_particles
