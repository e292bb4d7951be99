"""Input scripts read as LAMMPS reads them for what stressgrid needs: continuations, comments,
include, variables, compute keywords (none: LIGGGHTS's default set) and fix gravity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg
from stressgrid.io._script import commands, gravity
from stressgrid.io.lammps import parse_computes
from stressgrid.io.liggghts import DEFAULT_KEYWORDS, column_names

ROOT = Path(__file__).resolve().parents[1]
BED = ROOT / "data" / "lammps_bed"
LIG = ROOT / "data" / "liggghts_bed"


def test_continuations_comments_variables_and_include(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "computes.in").write_text(
        "compute ${name} all pair/gran/local pos id &\n    force contactPoint  # the contacts\n")
    main = tmp_path / "in.main"
    main.write_text('variable name string pgl\nvariable g equal 9.81\nvariable a index 30 40\n'
                    'print "a # inside quotes"\ninclude sub/computes.in\n'
                    "fix 1 all gravity ${g} vector 0 -1 0\nfix 2 all gravity v_g chute $a\n")
    cmds = commands(main)
    words = [w for _, _, w in cmds]
    assert ["print", "a # inside quotes"] in words
    assert ["compute", "pgl", "all", "pair/gran/local", "pos", "id", "force",
            "contactPoint"] in words
    where = {tuple(w[:2]): (p.name, line) for p, line, w in cmds}
    assert where[("compute", "pgl")] == ("computes.in", 1)
    assert parse_computes(main) == {"pgl": ("pair/gran/local", ["pos", "id", "force",
                                                                "contactPoint"])}
    g = gravity(cmds, "gravity=")                      # the last fix wins: chute at 30 degrees
    assert np.allclose(g, [9.81 * np.sin(np.radians(30)), 0, -9.81 * np.cos(np.radians(30))])
    loop = tmp_path / "in.loop"
    loop.write_text("include in.loop\n")
    with pytest.raises(sg.InputError, match="includes itself"):
        commands(loop)
    missing = tmp_path / "in.missing"
    missing.write_text("units si\ninclude nowhere.in\n")
    with pytest.raises(sg.InputError, match=r"in.missing, line 2: include nowhere.in"):
        commands(missing)


def test_a_compute_without_keywords_has_liggghts_default_columns(tmp_path):
    script = tmp_path / "in.default"
    script.write_text("compute cpl all pair/gran/local\n")
    assert parse_computes(script) == {"cpl": ("pair/gran/local", [])}
    names = column_names([], n_columns=3 * 6 + 3 + 3 + 3 + 3 + 1)  # pos vel id force torque
    assert names[:6] == ["x1", "y1", "z1", "x2", "y2", "z2"] and "contactArea" in names
    assert "history1" in names and "history3" in names
    assert list(DEFAULT_KEYWORDS) == ["pos", "vel", "id", "force", "torque", "history",
                                      "contactArea"]


def test_liggghts_script_through_include_and_variables_reads_the_same(tmp_path):
    text = (LIG / "in.bed").read_text()
    line = next(l for l in text.splitlines() if l.startswith("compute") and "pgl" in l)
    kws = line.split("pair/gran/local", 1)[1].strip()
    (tmp_path / "contacts.in").write_text(f"variable kws string \"{kws}\"\n"
                                          f"compute pgl all pair/gran/local ${{kws}}\n")
    rest = "\n".join(l for l in text.splitlines() if not (l.startswith("compute")
                                                          and "pgl" in l))
    (tmp_path / "in.split").write_text("include contacts.in\n" + rest + "\n")
    files = [LIG / f"bed.{k}.dump" for k in ("atoms", "pairs", "walls")]
    one = sg.read(files[0], format="liggghts", contacts=files[1], walls=files[2],
                  input=LIG / "in.bed")
    two = sg.read(files[0], format="liggghts", contacts=files[1], walls=files[2],
                  input=tmp_path / "in.split")
    pd.testing.assert_frame_equal(sg.compare(one), sg.compare(two))
    assert np.allclose(one.gravity, two.gravity)


def test_lammps_gravity_comes_from_the_script(tmp_path):
    files = dict(contacts=BED / "bed.pairs.dump", walls=BED / "bed.walls.dump")
    side = tmp_path / "in.side"
    side.write_text("units si\nvariable g equal 9.81\nfix down all gravity ${g} vector 0 -1 0\n")
    none = tmp_path / "in.none"
    none.write_text("units si\nrun 1000\n")
    assert np.allclose(sg.read(BED / "bed.atoms.dump", input=side, **files).gravity,
                       [0, -9.81, 0])
    assert np.allclose(sg.read(BED / "bed.atoms.dump", input=none, **files).gravity, [0, 0, 0])
    assert np.allclose(sg.read(BED / "bed.atoms.dump", **files).gravity, [0, 0, -9.81])
    given = sg.read(BED / "bed.atoms.dump", input=side, gravity=(0, 0, -1), **files)
    assert np.allclose(given.gravity, [0, 0, -1])          # an explicit gravity wins
