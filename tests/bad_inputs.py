"""The corpus of bad inputs and misuses of the ``stressgrid`` command line (issue: nothing a user
types or feeds breaks stressgrid, and nothing they have is lost).

:func:`build` writes every bad file under a directory and returns the cases: the command line,
the exit code it must give and a fragment its one-line message must hold. Most files are made by
mutating the valid fixtures of each reader in the same few ways (empty, truncated inside a row, a
row with a field missing, a word where a number belongs, NaN, binary garbage, a truncated gzip, a run of
flipped bytes), so every reader meets every kind of damage; the rest are the specific traps found
by trying the tools as a new user would.

``test_bad_inputs.py`` runs each case as a subprocess of the console script, except the
mutated reader files (the bulk of the corpus, one reader's parsing each), which it runs through
``stressgrid.cli.main`` in the test process to spare an interpreter start-up per case.
"""

from __future__ import annotations

import gzip
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BED = ROOT / "data" / "lammps_bed"
LIG = HERE.parent / "data" / "liggghts_bed"
MER = HERE / "data" / "mercury"
YADE = HERE / "data" / "yade"
PE3 = HERE / "data" / "paraellip3d"

USAGE, INPUT, OK = 2, 1, 0


@dataclass
class Case:
    id: str
    argv: list
    code: int
    fragment: str = ""          # in the one error line (case-insensitive); "" for OK cases
    untouched: dict = field(default_factory=dict)     # path -> bytes it must still hold
    absent: list = field(default_factory=list)        # paths that must not exist afterwards
    stdin: bytes | None = None
    stdout: str = ""            # a fragment the output must hold (for OK cases that warn)
    subprocess: bool = True     # False: run through stressgrid.cli.main in the test process


#: mutated files whose outcome is not "exit 1 naming the damaged file", and why
SPECIAL = {
    # the third column of these is one the reader does not use (the wall dump's x: positions
    # come from the atoms dump; LIGGGHTS' pos of particle i likewise): reading is right
    "lammps-walls-nan": (OK, ""),
    "liggghts-pairs-nan": (OK, ""),
    # YADE's wall list is "id name": a word or 'nan' in place of a name is a (strange) name
    "yade-walls-word": (OK, ""),
    "yade-walls-nan": (OK, ""),
    # a damaged wall list leaves wall bodies unlisted: the interaction file's row that names
    # one is reported, with the hint to list the walls
    "yade-walls-truncated": (INPUT, "neither a particle nor a listed wall"),
    "yade-walls-field_missing": (INPUT, "neither a particle nor a listed wall"),
    "yade-walls-byteflip": (INPUT, "neither a particle nor a listed wall"),
}


# ------------------------------------------------------------------ the readers and their files
def _sources(tmp: Path):
    """name -> (argv of `info` reading it, {role: path}) for one fixture per reader."""
    h5 = tmp / "bed.h5"
    if not h5.exists():
        import stressgrid as sg

        sg.write(h5, sg.read(BED / "particles.csv", contacts=BED / "contacts.csv",
                             walls=BED / "walls.csv"))
    return {
        "lammps": (["{atoms}", "{pairs}", "{walls}"],
                   {"atoms": BED / "bed.atoms.dump", "pairs": BED / "bed.pairs.dump",
                    "walls": BED / "bed.walls.dump"}),
        "csv": (["{particles}", "{contacts}", "{walls}"],
                {"particles": BED / "particles.csv", "contacts": BED / "contacts.csv",
                 "walls": BED / "walls.csv"}),
        "liggghts": (["{atoms}", "{pairs}", "{walls}", "--format", "liggghts", "--script",
                      "{script}"],
                     {"atoms": LIG / "bed.atoms.dump", "pairs": LIG / "bed.pairs.dump",
                      "walls": LIG / "bed.walls.dump", "script": LIG / "in.bed"}),
        "mercury": (["{data}", "{fstat}", "--density", "2650"],
                    {"data": MER / "run.data", "fstat": MER / "run.fstat"}),
        "yade": (["{particles}", "{interactions}", "{walls}"],
                 {"particles": YADE / "bed_particles.txt",
                  "interactions": YADE / "bed_interactions.txt", "walls": YADE / "bed_walls.txt"}),
        "paraellip3d": (["{particles}", "{contacts}", "{boundary}"],
                        {"particles": PE3 / "deposit_particle_003",
                         "contacts": PE3 / "deposit_contact_003.p00000",
                         "boundary": PE3 / "deposit_bdrycntc_003"}),
        "h5": (["{file}"], {"file": h5}),
    }


def _data_line(lines, lo=0.3):
    """Index of a data row well inside the file (not a header or an ITEM line)."""
    for k in range(int(len(lines) * lo), len(lines)):
        s = lines[k].strip()
        if s and not s.startswith(("#", "ITEM", "%")) and len(s.replace(",", " ").split()) >= 2:
            return k
    raise AssertionError("no data line")


def _split(line):
    sep = "," if "," in line else None
    return (line.split(sep), sep or " ")


def _mutations(text: str):
    """name -> mutated bytes of one text file (each a kind of damage a user meets)."""
    lines = text.splitlines()
    k = _data_line(lines)
    fields, sep = _split(lines[k])
    out = {"empty": b""}
    # truncated inside a row, after its third field (so the row is short, not just shorter)
    cut = sep.join(fields[:3]) + sep
    out["truncated"] = ("\n".join(lines[:k] + [cut]) + "").encode()
    short = lines[:k] + [sep.join(fields[:-2])] + lines[k + 1:]
    out["field_missing"] = ("\n".join(short) + "\n").encode()
    col = min(2, len(fields) - 1)
    word = list(fields)
    word[col] = "abc"
    out["word"] = ("\n".join(lines[:k] + [sep.join(word)] + lines[k + 1:]) + "\n").encode()
    nan = list(fields)
    nan[col] = "nan"        # the third column: a coordinate in most formats here
    out["nan"] = ("\n".join(lines[:k] + [sep.join(nan)] + lines[k + 1:]) + "\n").encode()
    rng = np.random.default_rng(7)
    out["binary"] = bytes(rng.integers(0, 256, 4096, dtype=np.uint8))
    whole = gzip.compress(text.encode(), mtime=0)
    out["gzip"] = whole[: len(whole) // 2]           # a gzip stream cut in half
    raw = bytearray(text.encode())
    mid = len(raw) // 2
    raw[mid:mid + 64] = bytes(rng.integers(128, 256, 64, dtype=np.uint8))
    out["byteflip"] = bytes(raw)
    return out


def _h5_mutations(src: Path, tmp: Path):
    """name -> path of a damaged copy of a stressgrid HDF5 file."""
    out = {}
    data = src.read_bytes()
    p = tmp / "h5_truncated.h5"
    p.write_bytes(data[: len(data) // 2])
    out["truncated"] = p
    p = tmp / "h5_empty.h5"
    p.write_bytes(b"")
    out["empty"] = p
    for name, edit in [
        ("no_dataset", lambda f: f.__delitem__("frames/00000000/particles/x")),
        ("no_group", lambda f: f.__delitem__("frames/00000000/particles")),
        ("no_frames", lambda f: f.__delitem__("frames")),
        ("no_gravity", lambda f: f["frames/00000000"].attrs.__delitem__("gravity")),
        ("no_columns", lambda f: f["frames/00000000/contacts"].attrs.__delitem__("columns")),
        ("bad_columns", lambda f: f["frames/00000000/contacts"].attrs.__setitem__("columns",
                                                                                  "not json")),
        ("short_dataset", lambda f: (f.__delitem__("frames/00000000/particles/y"),
                                     f.create_dataset("frames/00000000/particles/y",
                                                      data=np.zeros(3)))),
        ("foreign", lambda f: (f.attrs.__setitem__("format", "other"))),
    ]:
        p = tmp / f"h5_{name}.h5"
        shutil.copy(src, p)
        with h5py.File(p, "r+") as f:
            edit(f)
        out[name] = p
    return out


def _argv(template, paths):
    return [a.format(**{k: str(v) for k, v in paths.items()}) for a in template]


# ------------------------------------------------------------------ the corpus
def build(tmp: Path) -> list:
    tmp.mkdir(parents=True, exist_ok=True)
    cases = []
    sources = _sources(tmp)

    # 1. every reader, every file it reads, every kind of damage: exit 1 naming the file
    for reader, (template, paths) in sources.items():
        if reader == "h5":
            continue
        for role, path in paths.items():
            if role == "script":
                continue
            for kind, data in _mutations(path.read_text()).items():
                bad = tmp / f"{reader}_{role}_{kind}{path.suffix}"
                bad.write_bytes(data)
                argv = ["info"] + _argv(template, {**paths, role: bad})
                name = f"{reader}-{role}-{kind}"
                code, fragment = SPECIAL.get(name, (INPUT, bad.name))
                cases.append(Case(name, argv, code, fragment, subprocess=False))
    for kind, path in _h5_mutations(sources["h5"][1]["file"], tmp).items():
        cases.append(Case(f"h5-{kind}", ["info", str(path)], INPUT, path.name))

    lam_t, lam = sources["lammps"]
    atoms = lam["atoms"].read_text()
    pairs = lam["pairs"].read_text()
    walls = lam["walls"].read_text()

    def dump(name, text):
        p = tmp / name
        p.write_text(text)
        return p

    def lammps(name, argv_tail=(), code=INPUT, fragment=None, atoms_text=None, pairs_text=None,
               walls_text=None, command="info"):
        pa = dump(f"{name}.atoms.dump", atoms_text) if atoms_text is not None else lam["atoms"]
        pp = dump(f"{name}.pairs.dump", pairs_text) if pairs_text is not None else lam["pairs"]
        pw = dump(f"{name}.walls.dump", walls_text) if walls_text is not None else lam["walls"]
        argv = [command, str(pa), str(pp), str(pw), *argv_tail]
        frag = fragment if fragment is not None else (pa.name if atoms_text is not None
                                                      else pp.name)
        cases.append(Case(f"lammps-{name}", argv, code, frag))

    # 2. LAMMPS dumps: absurd counts, zero atoms, huge values, frames out of order
    lammps("count-negative", atoms_text=atoms.replace("NUMBER OF ATOMS\n600", "NUMBER OF ATOMS\n-5"),
           fragment="number of atoms")
    lammps("count-absurd", atoms_text=atoms.replace("NUMBER OF ATOMS\n600",
                                                    "NUMBER OF ATOMS\n100000000000"),
           fragment="number of atoms")
    lammps("count-word", atoms_text=atoms.replace("NUMBER OF ATOMS\n600", "NUMBER OF ATOMS\nsix"),
           fragment="number of atoms")
    lammps("count-more", atoms_text=atoms.replace("NUMBER OF ATOMS\n600", "NUMBER OF ATOMS\n601"),
           fragment="truncated: 600 of 601 rows")
    head = atoms[: atoms.index("ITEM: ATOMS")]
    header = atoms.splitlines()[8]
    zero = head.replace("NUMBER OF ATOMS\n600", "NUMBER OF ATOMS\n0") + header + "\n"
    lammps("zero-atoms-with-pairs", atoms_text=zero, fragment="the atoms frame has none")
    phead = pairs[: pairs.index("ITEM: ENTRIES")]
    no_pairs = phead.replace("NUMBER OF ENTRIES\n1224", "NUMBER OF ENTRIES\n0") + \
        pairs.splitlines()[8] + "\n"
    zp = dump("zero.pairs.dump", no_pairs)
    za = dump("zero.atoms.dump", zero)
    cases.append(Case("lammps-zero-atoms", ["compare-formulas", str(za), str(zp)], INPUT,
                      "no particles"))
    rows = atoms.splitlines()
    big = rows[:9] + [" ".join(r.split()[:11] + ["1e308", "1e308", "1e308"] + r.split()[14:])
                      for r in rows[9:]]
    lammps("force-1e308", atoms_text="\n".join(big) + "\n", command="compare-formulas",
           fragment="1e+308")
    pr = pairs.splitlines()
    bigp = pr[:9] + [" ".join(r.split()[:8] + ["1e308", "-1e308", "1e308"] + r.split()[11:])
                     for r in pr[9:]]
    lammps("pair-force-1e308", pairs_text="\n".join(bigp) + "\n", command="compare-formulas",
           fragment="overflow")
    unknown = pr[:9] + [" ".join([pr[9].split()[0], "99999"] + pr[9].split()[2:])] + pr[10:]
    lammps("pair-unknown-id", pairs_text="\n".join(unknown) + "\n", fragment="99999")
    dup = rows[:9] + [rows[9], rows[9]] + rows[11:]
    lammps("duplicate-id", atoms_text="\n".join(dup) + "\n", fragment="id 1 appears twice")
    negr = rows[:9] + [" ".join(rows[9].split()[:14] + ["-0.0015"] + rows[9].split()[15:])] \
        + rows[10:]
    lammps("radius-negative", atoms_text="\n".join(negr) + "\n", fragment="radius")
    two = atoms.replace("TIMESTEP\n150000", "TIMESTEP\n150100") + atoms
    lammps("timestep-backwards", atoms_text=two, pairs_text=pairs + pairs,
           fragment="timestep 150000 follows timestep 150100")
    # LAMMPS lets atoms be lost or inserted between frames: a changing count is read
    more = atoms.replace("NUMBER OF ATOMS\n600", "NUMBER OF ATOMS\n601") + \
        "601 1 0.015 0.015 0.07 0 0 0 0 0 0 0 0 -3.675e-4 0.0015 3.7463492394058283e-05\n"
    lammps("count-changes", atoms_text=atoms.replace("TIMESTEP\n150000", "TIMESTEP\n149000")
           + more, pairs_text=pairs.replace("TIMESTEP\n150000", "TIMESTEP\n149000") + pairs,
           walls_text=walls.replace("TIMESTEP\n150000", "TIMESTEP\n149000") + walls, code=OK)
    lammps("no-ITEM", atoms_text="hello\n" + atoms, fragment="ITEM")
    lammps("box-word", atoms_text=atoms.replace("-1.0000000000000000e-03 3.1000000000000000e-02",
                                                "-1e-3 lots", 1), fragment="box")
    lammps("no-radius", atoms_text=atoms.replace(" radius mass", " rad mass"),
           fragment="radius")
    lammps("mapping-on-lammps", ["--mapping", str(tmp / "m.toml")], USAGE, "--mapping")
    lammps("density-on-lammps", ["--density", "2650"], USAGE, "--density")
    lammps("units-bogus", ["--units", "furlongs"], USAGE, "furlongs")
    # SI data read as cgs: the numbers are read, and the checks say the units are doubtful
    cases.append(Case("lammps-units-doubtful", ["compare-formulas", str(lam["atoms"]),
                                                str(lam["pairs"]), str(lam["walls"]), "--units",
                                                "cgs"], OK, stdout="closes in units 'si'"))

    mdata = (MER / "run.data").read_text()
    first, rest = mdata.split("\n", 1)
    later = first.replace(" 0.6271601155 ", " 0.7 ", 1)
    m2 = dump("backwards.data", later + "\n" + rest + mdata)
    cases.append(Case("mercury-time-backwards", ["info", str(m2), "--density", "2650"], INPUT,
                      "snapshots out of order"))

    # 3. CLI usage: exit 2 and the flag named; nothing read or written
    base = [str(lam["atoms"]), str(lam["pairs"]), str(lam["walls"])]
    out = tmp / "out"
    out.mkdir(exist_ok=True)
    usage = [
        ("volume-negative", ["compare-formulas", *base, "--volume", "-1"], "--volume"),
        ("volume-tiny", ["compare-formulas", *base, "--volume", "1e-320"], "--volume"),
        ("volume-word", ["compare-formulas", *base, "--volume", "big"], "--volume"),
        ("volume-inf", ["compare-formulas", *base, "--volume", "inf"], "--volume"),
        ("formula-bogus", ["grid", *base, "--shape", "2x2x2", "--formula", "bogus"], "bogus"),
        ("formulas-bogus", ["compare-formulas", *base, "--formulas", "bagi,bogus"], "bogus"),
        ("every-zero", ["series", *base, "--shape", "2x2x2", "--every", "0"], "--every"),
        ("every-negative", ["series", *base, "--shape", "2x2x2", "--every", "-1"], "--every"),
        ("frame-out-of-range", ["convert", *base, "-o", str(out / "f99.vtp"), "--frame", "99"],
         "--frame"),
        ("format-unknown", ["info", *base, "--format", "xlsx"], "xlsx"),
        ("slice-bogus", ["plot", *base, "--shape", "3x3x3", "--slice", "q", "-o",
                         str(out / "s.png")], "--slice"),
        ("slice-outside", ["plot", *base, "--shape", "3x3x3", "--slice", "z=5", "-o",
                           str(out / "s2.png")], "--slice"),
        ("shape-huge", ["grid", *base, "--shape", "2000x2000x2000"], "--shape"),
        ("shape-zero", ["grid", *base, "--shape", "0x2x2"], "--shape"),
        ("shape-word", ["grid", *base, "--shape", "threebythree"], "--shape"),
        ("region-inverted", ["compare-formulas", *base, "--region", "0.03,0,0,0,0.03,0.02"],
         "--region"),
        ("region-short", ["compare-formulas", *base, "--region", "0,0,0,1"], "--region"),
        ("bounds-word", ["grid", *base, "--shape", "2x2x2", "--bounds", "a,b,c,d,e,f"],
         "--bounds"),
        ("origin-nan", ["compare-formulas", *base, "--origin", "nan,0,0"], "--origin"),
        ("probe-outside", ["sweep", *base, "--shapes", "1x1x1", "--probe", "5,5,5"], "--probe"),
        ("shapes-empty", ["sweep", *base, "--shapes", ""], "--shapes"),
        ("too-many-inputs", ["info", *base, base[0]], "at most 3"),
        ("contacts-twice", ["info", *base[:2], "--contacts", base[1]], "twice"),
        ("walls-infer-no-box", ["info", base[0], base[1], "--walls", "infer"], "--box"),
        ("box-without-infer", ["info", *base, "--box", "0,0,0,1,1,1"], "--box"),
        ("box-short", ["info", base[0], base[1], "--walls", "infer", "--box", "0,0,0,1,1"],
         "--box"),
        ("output-suffix", ["grid", *base, "--shape", "2x2x2", "-o", str(out / "g.xlsx")],
         "g.xlsx"),
        ("plot-suffix", ["plot", *base, "--shape", "2x2x2", "-o", str(out / "p.jpg")],
         "p.jpg"),
        ("convert-suffix", ["convert", *base, "-o", str(out / "c.txt")], "c.txt"),
        ("bad-flag", ["info", *base, "--frobnicate"], "frobnicate"),
        ("no-command", [], "command"),
        ("isosurface-range", ["plot", *base, "--shape", "3x3x3", "--isosurface", "1e12", "-o",
                              str(out / "iso.png")], "--isosurface"),
    ]
    for name, argv, frag in usage:
        cases.append(Case(f"usage-{name}", argv, USAGE, frag))
    for name in ("s.png", "s2.png", "g.xlsx", "p.jpg", "c.txt", "f99.vtp", "iso.png"):
        cases[-1].absent.append(out / name)

    # 4. regions and volumes that would give silently wrong numbers
    cases.append(Case("region-empty", ["compare-formulas", *base, "--region",
                                       "5,5,5,6,6,6"], INPUT, "no particles"))
    # values starting with '-' where numbers are expected: accepted
    cases.append(Case("region-negative-ok", ["compare-formulas", *base, "--region",
                                             "-0.001,0,0,0.05,0.05,0.05"], OK))
    cases.append(Case("bounds-negative-ok", ["grid", *base, "--shape", "2x2x2", "--bounds",
                                             "-0.001,-0.001,-0.001,0.031,0.031,0.02"], OK))
    cases.append(Case("origin-negative-ok", ["compare-formulas", *base, "--origin",
                                             "-0.015,-0.015,0"], OK))
    cases.append(Case("probe-negative-ok", ["sweep", *base, "--shapes", "1x1x1,2x2x2",
                                            "--bounds", "-0.001,-0.001,-0.001,0.031,0.031,0.02",
                                            "--probe", "-0.0005,0.01,0.01"], OK))

    # 5. inputs that are not files, and outputs that must not be touched
    cases.append(Case("input-missing", ["info", str(tmp / "nope.dump")], INPUT, "nope.dump"))
    cases.append(Case("input-directory", ["info", str(tmp)], INPUT, "directory"))
    keep = out / "keep.vti"
    keep.write_bytes(b"the user's own file\n")
    cases.append(Case("output-exists", ["grid", *base, "--shape", "2x2x2", "-o", str(keep)],
                      INPUT, "exists", untouched={keep: keep.read_bytes()}))
    keep_png = out / "keep.png"
    keep_png.write_bytes(b"the user's figure\n")
    cases.append(Case("multi-output-second-exists",
                      ["sweep", *base, "--shapes", "1x1x1", "-o", str(out / "sweep_new.csv"),
                       "--plot", str(keep_png)], INPUT, "exists",
                      untouched={keep_png: keep_png.read_bytes()},
                      absent=[out / "sweep_new.csv"]))
    cases.append(Case("multi-output-same-path",
                      ["sweep", *base, "--shapes", "1x1x1", "-o", str(out / "same.png"),
                       "--plot", str(out / "same.png")], USAGE, "twice",
                      absent=[out / "same.png"]))
    afile = out / "a_file"
    afile.write_text("x")
    cases.append(Case("output-parent-is-file", ["grid", *base, "--shape", "2x2x2", "-o",
                                                str(afile / "g.vti")], INPUT, "a_file",
                      untouched={afile: b"x"}))
    cases.append(Case("output-is-directory", ["grid", *base, "--shape", "2x2x2", "-o",
                                              str(out) + "/", "--force"], USAGE, "out"))
    # a file system that refuses new files (permissions do not stop root, which CI runs as)
    cases.append(Case("output-unwritable", ["compare-formulas", *base, "--json", "-o",
                                            "/proc/sg_c.json"], INPUT, "sg_c.json"))
    cases.append(Case("convert-tables-exist", ["convert", *base, "-o", str(out)], INPUT,
                      "exists", untouched={}))
    (out / "particles.csv").write_text("mine\n")
    cases[-1].untouched[out / "particles.csv"] = b"mine\n"

    # 6. the generic table reader's TOML mapping
    mapping_cases = {
        "toml-syntax": ("[particles\nx = 'X'\n", "toml"),
        "toml-factor-string": ("[particles.x]\ncolumn = 'x'\nfactor = 'ten'\n", "factor"),
        "toml-table-string": ("particles = 'x'\n", "particles"),
        "toml-unknown-column": ("[particles]\nq = 'x'\n", "q"),
        "toml-missing-source": ("[particles]\nx = 'nothere'\n", "nothere"),
    }
    for name, (text, frag) in mapping_cases.items():
        m = tmp / f"{name}.toml"
        m.write_text(text)
        cases.append(Case(name, ["info", str(BED / "particles.csv"), str(BED / "contacts.csv"),
                                 "--format", "table", "--mapping", str(m)], INPUT, frag))
    cases.append(Case("toml-missing-file", ["info", str(BED / "particles.csv"),
                                            "--format", "table", "--mapping",
                                            str(tmp / "none.toml")], INPUT, "none.toml"))
    return cases
