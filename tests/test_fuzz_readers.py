"""Property-based fuzzing of every text reader: a valid file, truncated anywhere, with bytes
flipped, or with a field deleted from a row, reads either as a Snapshot or raises
stressgrid.InputError, and never anything else (no IndexError, no numpy error, no hang)."""

from __future__ import annotations

import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import stressgrid as sg
from bad_inputs import BED, LIG, MER, PE3, YADE

#: reader name -> (the file that is damaged, how to read it given that file's damaged copy)
READERS = {
    "lammps-atoms": (BED / "bed.atoms.dump", lambda p: sg.read(
        p, contacts=BED / "bed.pairs.dump", walls=BED / "bed.walls.dump")),
    "lammps-pairs": (BED / "bed.pairs.dump", lambda p: sg.read(
        BED / "bed.atoms.dump", contacts=p, walls=BED / "bed.walls.dump")),
    "table": (BED / "contacts.csv", lambda p: sg.read(
        BED / "particles.csv", contacts=p, walls=BED / "walls.csv")),
    "liggghts": (LIG / "bed.pairs.dump", lambda p: sg.read(
        LIG / "bed.atoms.dump", format="liggghts", contacts=p, walls=LIG / "bed.walls.dump",
        input=LIG / "in.bed")),
    "mercury": (MER / "run.fstat", lambda p: sg.read(MER / "run.data", contacts=p,
                                                     density=2650.0)),
    "yade": (YADE / "bed_interactions.txt", lambda p: sg.read(
        YADE / "bed_particles.txt", contacts=p, walls=YADE / "bed_walls.txt")),
    "paraellip3d": (PE3 / "deposit_particle_003", lambda p: sg.read(
        p, contacts=PE3 / "deposit_contact_003.p00000", walls=PE3 / "deposit_bdrycntc_003")),
    "paraellip3d-boundary": (PE3 / "deposit_bdrycntc_003", lambda p: sg.read(
        PE3 / "deposit_particle_003", contacts=PE3 / "deposit_contact_003.p00000", walls=p)),
    "mercury-data": (MER / "run.data", lambda p: sg.read(p, contacts=MER / "run.fstat",
                                                          density=2650.0)),
    "yade-particles": (YADE / "bed_particles.txt", lambda p: sg.read(
        p, format="yade", contacts=YADE / "bed_interactions.txt", walls=YADE / "bed_walls.txt")),
    "liggghts-atoms": (LIG / "bed.atoms.dump", lambda p: sg.read(
        p, format="liggghts", contacts=LIG / "bed.pairs.dump", walls=LIG / "bed.walls.dump",
        input=LIG / "in.bed")),
    "table-particles": (BED / "particles.csv", lambda p: sg.read(
        p, format="table", contacts=BED / "contacts.csv", walls=BED / "walls.csv")),
}


def _damage(data: bytes, kind: str, a: float, b: float, flips: list) -> bytes:
    if kind == "truncate":
        return data[: int(a * len(data))]
    if kind == "flip":
        raw = bytearray(data)
        for pos, byte in flips:
            raw[int(pos * (len(raw) - 1))] = byte
        return bytes(raw)
    lines = data.split(b"\n")
    k = int(a * (len(lines) - 1))
    sep = b"," if b"," in lines[k] else b" "
    fields = lines[k].split(sep)
    if len(fields) > 1:
        del fields[int(b * (len(fields) - 1))]
    lines[k] = sep.join(fields)
    return b"\n".join(lines)


damage = st.tuples(st.sampled_from(["truncate", "flip", "delete_field"]),
                   st.floats(0, 1), st.floats(0, 1),
                   st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1,
                            max_size=6))


@pytest.mark.parametrize("reader", sorted(READERS))
def test_damaged_file_reads_or_raises_input_error(reader):
    source, read = READERS[reader]
    data = source.read_bytes()
    work = Path(tempfile.mkdtemp(prefix="sg-fuzz-"))
    target = work / source.name
    outcomes = {"read": 0, "refused": 0}

    @seed(20261216)
    @settings(max_examples=200, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(damage)
    def check(d):
        target.write_bytes(_damage(data, *d))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                snap = read(target)
        except sg.InputError as exc:
            assert str(exc).strip(), "an empty message"
            outcomes["refused"] += 1
            return
        # what was read is a whole, valid snapshot
        assert snap.n_particles > 0
        assert np.all(np.isfinite(snap.x)) and np.all(np.isfinite(snap.contact_force))
        outcomes["read"] += 1

    try:
        check()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    assert outcomes["refused"] > 0
