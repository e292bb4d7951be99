"""examples/lab/lab_tests.py keeps running: its isotropic + triaxial stages on a small bed (the
LIGGGHTS peer bed, a few thousand steps), as a user would call them from Python."""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import stressgrid as sg

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "tests" / "data" / "liggghts_peer"


@pytest.fixture
def lab(tmp_path):
    """examples/lab/lab_tests.py as a module, its runs' outputs in tmp_path."""
    spec = importlib.util.spec_from_file_location("lab_tests", ROOT / "examples" / "lab" /
                                                  "lab_tests.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.OUT = tmp_path / "out"
    return module


@pytest.mark.slow
def test_the_triaxial_stages_run_and_the_lid_moves_as_asked(lab, tmp_path):
    bed = tmp_path / "bed.h5"
    sg.write(bed, sg.read(PEER / "peer.atoms.dump", format="liggghts"))
    soft = {"youngs_modulus": 1e8, "poisson_ratio": 0.25, "density": 2650.0, "friction": 0.5,
            "damping_ratio": 0.55}
    out = tmp_path / "triaxial.csv"
    table = lab.triaxial(bed, every=500, axial=0.002, rate=0.05, material=soft,
                         hold_until=0.004, results=out)
    written = pd.read_csv(out)
    assert list(written.columns) == list(table.columns) and len(written) == len(table)
    iso, tri = table[table.stage == "isotropic"], table[table.stage == "triaxial"]
    assert len(iso) >= 8 and len(tri) >= 1
    # the lid moved in at the rate asked: the axial strain the steps make, to rounding
    assert tri.axial_strain.iloc[-1] == pytest.approx(0.002, rel=0.02)
    assert np.isfinite(table.drop(columns="stage").to_numpy(float)).all()
    # the servo walls pushed: the sides' stress grew from nothing during the isotropic stage
    assert iso.sigma_3.iloc[-1] > iso.sigma_3.iloc[0]


@pytest.mark.slow
def test_the_periodic_triaxial_stages_run_and_the_cell_deforms_as_asked(lab, tmp_path):
    out = tmp_path / "periodic.csv"
    table = lab.periodic(every=1000, axial=0.002, rate=1.0, hold_until=0.002, results=out)
    written = pd.read_csv(out)
    assert list(written.columns) == list(table.columns) and len(written) == len(table)
    iso, tri = table[table.stage == "isotropic"], table[table.stage == "triaxial"]
    assert len(iso) == 5 and len(tri) == 5          # 4,004 steps: ln(1 / 0.998) / (1 /s · dt)
    # the cell compressed at the servo's largest rate, 2 /s, on every axis while still a gas
    assert iso.volumetric_strain.iloc[-1] == pytest.approx(1 - (1 - 2 * 5e-7) ** 15000,
                                                           rel=1e-6)
    assert tri.axial_strain.iloc[-1] == pytest.approx(0.002, rel=1e-3)
    # with no boundary, Weber's stress of the whole cell is Bagi's and the cell's own
    np.testing.assert_allclose(table.weber_szz, table.bagi_szz, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(table.bagi_szz, table.sigma_1, rtol=1e-9, atol=1e-9)
