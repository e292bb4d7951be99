"""The command line has what the Python API has: --frame, --frames, --gravity, --keywords,
--wall-keywords, --computes (each checked against the format, and each giving the API's
numbers)."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg

ROOT = Path(__file__).resolve().parents[1]
BED = ROOT / "data" / "lammps_bed"
LIG = ROOT / "data" / "liggghts_bed"
EXE = str(Path(sys.executable).with_name("stressgrid"))
FILES = [str(BED / f"bed.{k}.dump") for k in ("atoms", "pairs", "walls")]


def _run(*args):
    return subprocess.run([EXE, *map(str, args)], capture_output=True)


def _csv(r):
    assert r.returncode == 0, r.stderr.decode()
    return pd.read_csv(io.StringIO(r.stdout.decode()), index_col=0)


@pytest.fixture(scope="module")
def two_frames(tmp_path_factory):
    """The bed twice: the second frame at a later timestep with its contact forces doubled."""
    d = tmp_path_factory.mktemp("two")
    for kind in ("atoms", "pairs", "walls"):
        text = (BED / f"bed.{kind}.dump").read_text()
        marker = "ITEM: ENTRIES" if kind == "pairs" else "ITEM: ATOMS"
        head, _, rows = text.partition(marker)
        names = rows.splitlines()[0].split()
        lines = rows.splitlines()[1:]
        double = [k for k, n in enumerate(names) if kind == "pairs" and n in
                  ("fx", "fy", "fz", "p1", "p2", "p3")]
        out = []
        for line in lines:
            f = line.split()
            for k in double:
                f[k] = repr(2 * float(f[k]))
            out.append(" ".join(f))
        second = (head.replace("150000", "160000", 1) + marker + " " + " ".join(names) + "\n"
                  + "\n".join(out) + "\n")
        (d / f"bed.{kind}.dump").write_text(text + second)
    return [str(d / f"bed.{k}.dump") for k in ("atoms", "pairs", "walls")]


def test_frame_picks_the_frame_on_every_command(two_frames):
    first = _csv(_run("compare-formulas", *two_frames, "--csv", "--frame", "0"))
    last = _csv(_run("compare-formulas", *two_frames, "--csv"))
    assert not np.isclose(last.loc["weber", "s_zz"], first.loc["weber", "s_zz"])
    for frame, table in ((0, first), (-1, last)):
        api = sg.compare(sg.read(two_frames[0], contacts=two_frames[1], walls=two_frames[2],
                                 frame=frame))
        assert np.isclose(table.loc["weber", "s_zz"], api.loc["weber", "s_zz"], rtol=1e-8)
    r = _run("info", *two_frames, "--frame", "0")
    assert r.returncode == 0 and "150000" in r.stdout.decode()
    r = _run("grid", *two_frames, "--shape", "2x2x2", "--frame", "5")
    assert r.returncode == 2 and "--frame: 5 does not exist" in r.stderr.decode()


def test_frames_select_a_range_and_keep_the_run_numbers(two_frames, tmp_path):
    out = tmp_path / "s.csv"
    r = _run("series", *two_frames, "--shape", "1x1x1", "--frames", "1:", "-o", out)
    assert r.returncode == 0, r.stderr.decode()
    table = pd.read_csv(out)
    assert list(table["frame"]) == [1] and list(table["step"]) == [160000]
    for bad in ("1", "a:b", "0:2:0"):
        r = _run("series", *two_frames, "--shape", "1x1x1", "--frames", bad)
        assert r.returncode == 2 and "--frames" in r.stderr.decode()


def test_gravity_reaches_the_reader():
    r = _csv(_run("compare-formulas", *FILES, "--csv", "--gravity", "0,-9.81,0"))
    api = sg.compare(sg.read(FILES[0], contacts=FILES[1], walls=FILES[2],
                             gravity=(0.0, -9.81, 0.0)))
    default = sg.compare(sg.read(FILES[0], contacts=FILES[1], walls=FILES[2]))
    assert np.allclose(r.loc["desaxce", "s_zz"], api.loc["desaxce", "s_zz"], rtol=1e-8)
    assert not np.isclose(api.loc["desaxce", "s_yy"], default.loc["desaxce", "s_yy"])
    bad = _run("compare-formulas", *FILES, "--gravity", "0,9.81")
    assert bad.returncode == 2 and "--gravity: got 2 numbers" in bad.stderr.decode()


def test_liggghts_keywords_instead_of_a_script():
    files = [LIG / f"bed.{k}.dump" for k in ("atoms", "pairs", "walls")]
    with_script = _csv(_run("compare-formulas", *files, "--format", "liggghts", "--script",
                            LIG / "in.bed", "--csv"))
    pair_kw = "pos vel id force force_normal force_tangential torque contactArea delta contactPoint"
    wall_kw = "pos vel id force force_normal force_tangential torque contactArea delta"
    with_kw = _csv(_run("compare-formulas", *files, "--format", "liggghts", "--keywords",
                        pair_kw, "--wall-keywords", wall_kw, "--csv"))
    pd.testing.assert_frame_equal(with_script, with_kw)
    r = _run("compare-formulas", *FILES, "--keywords", "pos id")
    assert r.returncode == 2 and "does not apply to format 'lammps'" in r.stderr.decode()


def test_computes_flag_is_parsed_and_checked():
    from stressgrid.cli import UsageError, _computes

    assert _computes("pl:fx,fy,fz;w:p1 p2") == {"pl": ["fx", "fy", "fz"], "w": ["p1", "p2"]}
    for bad in ("pl", ":fx", "pl:", ";"):
        with pytest.raises(UsageError):
            _computes(bad)
    r = _run("info", *FILES, "--computes", "pl:fx,fy,fz")
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr.decode()


def test_info_says_when_walls_hold_the_bed_and_its_advice_works():
    r = _run("info", FILES[0], FILES[1])                   # the walls file left out
    text = r.stdout.decode()
    assert r.returncode == 0 and "held by walls whose contacts are missing" in text
    box = text.split("--walls infer --box ")[1].split()[0]
    assert "held by walls" not in _run("info", *FILES).stdout.decode()
    followed = _run("info", FILES[0], FILES[1], "--walls", "infer", "--box", box)
    assert followed.returncode == 0, followed.stderr.decode()
    out = followed.stdout.decode()
    assert "held by walls" not in out and "walls      inferred" in out
    snap = sg.read(FILES[0], contacts=FILES[1])
    assert sg.self_checks(snap)["held_by_walls"] > 0.9
    assert "held_by_walls" not in sg.self_checks(sg.read(FILES[0], contacts=FILES[1],
                                                         walls=FILES[2]))


def test_the_demo_liggghts_bed_reads_through_its_script():
    demo = LIG
    r = _run("compare-formulas", *(demo / f"bed.{k}.dump" for k in ("atoms", "pairs", "walls")),
             "--format", "liggghts", "--script", demo / "in.bed", "--csv")
    table = _csv(r)
    assert "c_pgl" not in r.stderr.decode() and np.isfinite(table["s_zz"]).all()


def test_every_option_has_help_text_and_help_lists_the_formulas():
    import argparse

    from stressgrid.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        for action in parser._actions:
            assert action.help, f"{name} {action.option_strings or action.dest}: no help text"
    text = sub.choices["compare-formulas"].format_help()
    for formula in sg.FORMULAS:
        assert formula in text
