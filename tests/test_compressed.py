"""Compressed dumps (.gz, .bz2, .xz, .zst) are read as the plain files, with the same numbers,
the frame index, streaming, and errors that name the compressed file."""

from __future__ import annotations

import bz2
import gzip
import lzma
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zstandard

import stressgrid as sg
from stressgrid.io import _compressed

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
NAMES = ("bed.atoms.dump", "bed.pairs.dump", "bed.walls.dump")
COMPRESS = {".gz": lambda b: gzip.compress(b, mtime=0), ".bz2": bz2.compress,
            ".xz": lzma.compress, ".zst": zstandard.ZstdCompressor().compress}
EXE = str(Path(sys.executable).with_name("stressgrid"))


def _write(tmp_path, ext, edit=None):
    out = []
    for n in NAMES:
        data = (BED / n).read_bytes()
        if edit is not None:
            data = edit(n, data)
        p = tmp_path / (n + ext)
        p.write_bytes(COMPRESS[ext](data))
        out.append(p)
    return out


@pytest.fixture(scope="module")
def plain():
    return sg.read(BED / NAMES[0], contacts=BED / NAMES[1], walls=BED / NAMES[2])


@pytest.mark.parametrize("ext", sorted(COMPRESS))
def test_every_compression_reads_as_the_plain_file(tmp_path, plain, ext):
    a, p, w = _write(tmp_path, ext)
    snap = sg.read(a, contacts=p, walls=w)
    assert snap.n_contacts == plain.n_contacts == 1224
    for name in sg.FORMULAS:
        assert sg.stress(snap, name).tobytes() == sg.stress(plain, name).tobytes()
    assert snap.meta["source"]["files"] == [str(a), str(p), str(w)]
    with sg.open(a, contacts=p, walls=w) as reader:      # streamed from the decompressed copy
        field = sg.grid_stress(reader.stream(chunk_rows=100), "bagi", (2, 2, 3))
    assert field.sigma.tobytes() == sg.grid_stress(plain, "bagi", (2, 2, 3)).sigma.tobytes()


def test_a_file_is_decompressed_once_and_frames_are_indexed(tmp_path):
    text = (BED / NAMES[0]).read_text()
    later = text.replace("ITEM: TIMESTEP\n150000\n", "ITEM: TIMESTEP\n160000\n", 1)
    p = tmp_path / "two.atoms.dump.gz"
    p.write_bytes(gzip.compress((text + later).encode()))
    before = len(_compressed._PLAIN)
    with sg.open(p) as frames:
        assert len(frames) == 2
        assert [frames[k].meta["step"] for k in range(2)] == [150000, 160000]
    with sg.open(p) as frames:
        assert len(frames) == 2
    assert len(_compressed._PLAIN) == before + 1


def test_errors_name_the_compressed_file(tmp_path):
    def bad_id(name, data):
        if name != "bed.pairs.dump":
            return data
        lines = data.decode().splitlines(keepends=True)
        fields = lines[20].split()
        fields[1] = "99999"
        lines[20] = " ".join(fields) + "\n"
        return "".join(lines).encode()

    a, p, w = _write(tmp_path, ".gz", bad_id)
    with pytest.raises(sg.InputError) as err:
        sg.read(a, contacts=p, walls=w)
    text = str(err.value)
    assert "bed.pairs.dump.gz" in text and "99999" in text and "stressgrid-" not in text
    cut = tmp_path / "cut.dump.xz"
    cut.write_bytes(lzma.compress((BED / NAMES[0]).read_bytes())[:500])
    r = subprocess.run([EXE, "info", str(cut)], capture_output=True)
    assert r.returncode == 1
    line = r.stderr.decode().strip()
    assert line.count("\n") == 0 and "cut.dump.xz" in line and "xz stream is damaged" in line


def test_cli_reads_gzip_dumps(tmp_path):
    a, p, w = _write(tmp_path, ".gz")
    r = subprocess.run([EXE, "info", str(a), "--contacts", str(p), "--walls", str(w)],
                       capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    assert "bed.atoms.dump.gz" in r.stdout.decode()
    plain = subprocess.run([EXE, "compare-formulas", str(BED / NAMES[0]), "--contacts",
                            str(BED / NAMES[1]), "--walls", str(BED / NAMES[2]), "--csv"],
                           capture_output=True)
    packed = subprocess.run([EXE, "compare-formulas", str(a), "--contacts", str(p), "--walls",
                             str(w), "--csv"], capture_output=True)
    assert packed.returncode == 0 and packed.stdout == plain.stdout
    assert np.isfinite(np.loadtxt(packed.stdout.decode().splitlines()[1:2], delimiter=",",
                                  usecols=range(1, 10))).all()
