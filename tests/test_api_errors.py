"""Wrong calls of the Python API raise stressgrid.InputError (a ValueError; wrong types also a
TypeError) whose one-line message names the argument and prints numbers plainly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg

BED = Path(__file__).resolve().parents[1] / "data" / "lammps_bed"
SNAP = sg.examples.random_assembly(60, seed=1)
FIELD = sg.grid_stress(SNAP, "bagi", (2, 2, 2))
P, C, W = BED / "particles.csv", BED / "contacts.csv", BED / "walls.csv"

CALLS = {
    # read / open
    "read-typo-kwarg": (lambda: sg.read(P, contacts=C, wall_piont="x"), "wall_piont"),
    "read-path-none": (lambda: sg.read(None), "path"),
    "read-path-int": (lambda: sg.read(5), "path"),
    "read-path-list": (lambda: sg.read([P, C]), "not files of one run"),
    "read-missing": (lambda: sg.read(BED / "nope.csv"), "no such file"),
    "read-directory": (lambda: sg.read(BED), "directory"),
    "read-format-unknown": (lambda: sg.read(P, format="xlsx"), "xlsx"),
    "read-frame-word": (lambda: sg.read(P, contacts=C, frame="last"), "frame"),
    "read-frame-out": (lambda: sg.read(P, contacts=C, frame=7), "frame 7"),
    "read-density-on-lammps": (lambda: sg.read(BED / "bed.atoms.dump", density=2650.0),
                               "density"),
    "open-box-without-infer": (lambda: sg.open(P, contacts=C, box=((0, 0, 0), (1, 1, 1))),
                               "box"),
    "open-infer-without-box": (lambda: sg.open(P, contacts=C, walls="infer"), "box"),
    # stress
    "stress-string-snap": (lambda: sg.stress(str(P), "bagi"), "snap"),
    "stress-none-snap": (lambda: sg.stress(None, "bagi"), "snap"),
    "stress-formula-int": (lambda: sg.stress(SNAP, 5), "formula"),
    "stress-formula-none": (lambda: sg.stress(SNAP, None), "formula"),
    "stress-formula-list": (lambda: sg.stress(SNAP, ["bagi", "weber"]), "formula"),
    "stress-formula-bogus": (lambda: sg.stress(SNAP, "bogus"), "bogus"),
    "stress-origin-word": (lambda: sg.stress(SNAP, "drescher", origin="abc"), "origin"),
    "stress-origin-two": (lambda: sg.stress(SNAP, "drescher", origin=(1, 2)), "origin"),
    "stress-origin-nan": (lambda: sg.stress(SNAP, "drescher", origin=(np.nan, 0, 0)),
                          "origin"),
    "stress-volume-list": (lambda: sg.stress(SNAP, "bagi", volume=[1, 2]), "volume"),
    "stress-volume-zero": (lambda: sg.stress(SNAP, "bagi", volume=0), "volume"),
    "stress-volume-neg": (lambda: sg.stress(SNAP, "bagi", volume=-1.0), "volume"),
    "stress-volume-inf": (lambda: sg.stress(SNAP, "bagi", volume=np.inf), "volume"),
    "stress-volume-tiny": (lambda: sg.stress(SNAP, "bagi", volume=1e-320), "volume"),
    "stress-volume-bool": (lambda: sg.stress(SNAP, "bagi", volume=True), "volume"),
    "stress-volume-word": (lambda: sg.stress(SNAP, "bagi", volume="big"), "volume"),
    "stress-kinematics": (lambda: sg.stress(SNAP, "bagi", kinematics="x"), "kinematics"),
    "stress-kinematics-none": (lambda: sg.stress(SNAP, "bagi", kinematics=None), "kinematics"),
    "stress-region-word": (lambda: sg.stress(SNAP, "bagi", region="all"), "region"),
    "stress-region-grid": (lambda: sg.stress(SNAP, "bagi", region=FIELD.grid), "region"),
    "stress-region-empty": (lambda: sg.stress(SNAP, "bagi", region=((5, 5, 5), (6, 6, 6))),
                            "no particles"),
    "stress-region-inverted": (lambda: sg.stress(SNAP, "bagi", region=((1, 1, 1), (0, 0, 0))),
                               "hi"),
    "stress-region-inf": (lambda: sg.stress(SNAP, "bagi", region=((0, 0, 0), (np.inf, 1, 1))),
                          "finite"),
    # grid_stress
    "grid-shape-bool": (lambda: sg.grid_stress(SNAP, "bagi", (True, 2, 2)), "shape"),
    "grid-shape-two": (lambda: sg.grid_stress(SNAP, "bagi", (2, 2)), "shape"),
    "grid-shape-zero": (lambda: sg.grid_stress(SNAP, "bagi", (0, 2, 2)), "shape"),
    "grid-shape-float": (lambda: sg.grid_stress(SNAP, "bagi", (2.5, 2, 2)), "shape"),
    "grid-shape-word": (lambda: sg.grid_stress(SNAP, "bagi", "3x3x3"), "shape"),
    "grid-shape-huge": (lambda: sg.grid_stress(SNAP, "bagi", (5000, 5000, 5000)), "cells"),
    "grid-shape-none": (lambda: sg.grid_stress(SNAP, "bagi", None), "shape"),
    "grid-bounds-word": (lambda: sg.grid_stress(SNAP, "bagi", (2, 2, 2), bounds="auto"),
                         "bounds"),
    "grid-bounds-empty": (lambda: sg.grid_stress(SNAP, "bagi", (2, 2, 2),
                                                 bounds=((5, 5, 5), (6, 6, 6))), "no particle"),
    "grid-formula-bogus": (lambda: sg.grid_stress(SNAP, shape=(2, 2, 2), formulas=["bagi", "x"]),
                           "'x'"),
    "grid-formula-empty": (lambda: sg.grid_stress(SNAP, shape=(2, 2, 2), formulas=[]),
                           "formula"),
    "grid-formula-both": (lambda: sg.grid_stress(SNAP, "bagi", (2, 2, 2), formulas="all"),
                          "formulas"),
    "grid-formula-none": (lambda: sg.grid_stress(SNAP, shape=(2, 2, 2)), "formula"),
    "grid-formula-bogus-one": (lambda: sg.grid_stress(SNAP, "bagj", (2, 2, 2)), "bagj"),
    "grid-snap-field": (lambda: sg.grid_stress(FIELD, "bagi", (2, 2, 2)), "snap"),
    # compare
    "compare-formulas-int": (lambda: sg.compare(SNAP, formulas=3), "formula"),
    "compare-volume-word": (lambda: sg.compare(SNAP, volume="v"), "volume"),
    "compare-string-snap": (lambda: sg.compare("snap.h5"), "snap"),
    # sweep
    "sweep-shapes-empty": (lambda: sg.sweep(SNAP, "bagi", []), "shapes"),
    "sweep-shapes-word": (lambda: sg.sweep(SNAP, "bagi", "3x3x3"), "shapes"),
    "sweep-shapes-int": (lambda: sg.sweep(SNAP, "bagi", 3), "shapes"),
    "sweep-shape-bad": (lambda: sg.sweep(SNAP, "bagi", [(1, 1, 1), (0, 1, 1)]), "shape"),
    "sweep-probe-word": (lambda: sg.sweep(SNAP, "bagi", [(1, 1, 1)], probes="middle"),
                         "probes"),
    "sweep-probe-outside": (lambda: sg.sweep(SNAP, "bagi", [(1, 1, 1)], probes=[(9, 9, 9)]),
                            "outside"),
    "sweep-formula-all": (lambda: sg.sweep(SNAP, "all", [(1, 1, 1)]), "formula"),
    # series
    "series-every-zero": (lambda: sg.series([SNAP], "bagi", (1, 1, 1), every=0), "every"),
    "series-every-float": (lambda: sg.series([SNAP], "bagi", (1, 1, 1), every=1.5), "every"),
    "series-bounds-word": (lambda: sg.series([SNAP], "bagi", (1, 1, 1), bounds="moving"),
                           "bounds"),
    # partial sums
    "partial-snap-word": (lambda: sg.partial_sums("x", FIELD.grid), "snap"),
    "partial-target-word": (lambda: sg.partial_sums(SNAP, "grid"), "target"),
    "partial-owned-shape": (lambda: sg.partial_sums(SNAP, FIELD.grid, owned=[True]), "owned"),
    # write
    "write-not-snapshot": (lambda: sg.write(BED / "x_never.h5", "snap"), "snapshot"),
    "write-exists": (lambda: sg.write(P, SNAP), "exists"),
    # Snapshot
    "snapshot-list": (lambda: sg.Snapshot([1, 2, 3]), "particles"),
    "snapshot-gravity": (lambda: sg.Snapshot(SNAP.particles, gravity=(0, 0)), "gravity"),
    "snapshot-ids-huge": (lambda: sg.Snapshot({"id": [2.0 ** 70, 1], "x": [0, 1], "y": [0, 0],
                                               "z": [0, 0], "radius": [0.5, 0.5],
                                               "mass": [1, 1]}), "id"),
    "snapshot-force-huge": (lambda: sg.Snapshot(SNAP.particles, {
        "i": [SNAP.ids[0]], "j": [SNAP.ids[1]], "cx": [0.0], "cy": [0.0], "cz": [0.0],
        "fx": [1e300], "fy": [0.0], "fz": [0.0]}), "fx"),
    # outputs
    "vtk-suffix": (lambda: FIELD.to_vtk(BED / "never.vtk"), ".vti"),
    "field-component": (lambda: FIELD.component("qq"), "qq"),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_wrong_call_raises_input_error(name):
    call, fragment = CALLS[name]
    with pytest.raises(sg.InputError) as info:
        call()
    msg = str(info.value)
    assert fragment.lower() in msg.lower(), msg
    assert "\n" not in msg
    assert "np.float64(" not in msg and "np.int64(" not in msg and "array(" not in msg, msg


def test_wrong_types_are_type_errors_too():
    for call in (lambda: sg.stress("file.h5", "bagi"), lambda: sg.stress(SNAP, 5),
                 lambda: sg.grid_stress(SNAP, "bagi", (True, 1, 1)),
                 lambda: sg.sweep(SNAP, "bagi", 3)):
        with pytest.raises(TypeError):
            call()


def test_nothing_written_by_failed_calls():
    assert not (BED / "x_never.h5").exists() and not (BED / "never.vtk").exists()
