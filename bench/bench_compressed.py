"""Benchmark: reading a gzip-compressed LAMMPS dump against the plain file, and against the
speed of single-threaded zlib decompression of the same file.

Run by hand:  .venv/bin/python bench/bench_compressed.py [--side 100]
Uses the dumps of bench_stream.py (written under /tmp/sg_bench_stream if missing), gzips the
contact dump once (level 6, as `gzip` does by default), then times, each in a fresh process:
zlib (Python's gzip module) decompressing to nothing, isal's igzip doing the same, and
`stressgrid grid` on the plain and on the compressed dumps.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_stream import run, write_dumps  # noqa: E402

EXE = str(Path(sys.executable).with_name("stressgrid"))
DRAIN = ("import sys, {mod} as m\n"
         "with m.open(sys.argv[1], 'rb') as f:\n"
         "    while f.read(1 << 24): pass\n")


def timed(cmd):
    return run(cmd)[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=100)
    ap.add_argument("--dir", default="/tmp/sg_bench_stream")
    args = ap.parse_args()
    d = Path(args.dir)
    d.mkdir(parents=True, exist_ok=True)
    atoms, pairs = write_dumps(d, args.side)
    gz = pairs.with_name(pairs.name + ".gz")
    if not gz.exists():
        from isal import igzip
        with open(pairs, "rb") as src, igzip.open(gz, "wb", compresslevel=3) as dst:
            while chunk := src.read(1 << 24):
                dst.write(chunk)
    mb = pairs.stat().st_size / 1e6
    print(f"contact dump {mb:.0f} MB, gzipped {gz.stat().st_size / 1e6:.0f} MB")
    py = sys.executable
    for label, mod in (("zlib (gzip module)", "gzip"), ("isal igzip", "isal.igzip")):
        t = timed([py, "-c", DRAIN.format(mod=mod), str(gz)])
        print(f"decompress only, {label}: {t:.2f} s = {mb / t:.0f} MB/s of dump")
    base = [EXE, "grid", str(atoms), "--shape", "20x20x20", "--force", "-o", str(d / "g.csv")]
    t_plain = timed(base[:3] + [str(pairs)] + base[3:])
    print(f"stressgrid grid, plain dumps: {t_plain:.2f} s")
    t_gz = timed(base[:3] + [str(gz)] + base[3:])
    print(f"stressgrid grid, gzipped contact dump: {t_gz:.2f} s "
          f"(+{t_gz - t_plain:.2f} s = {mb / max(t_gz - t_plain, 1e-9):.0f} MB/s of dump)")


if __name__ == "__main__":
    main()
