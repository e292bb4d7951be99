"""A periodic MercuryDPM run, written the way a serial MercuryDPM writes one (README of
tests/data/mercury for the layouts): the real LAMMPS bed of tests/data/lammps_peer (periodic in
x and z) with its periodic ghosts as .data rows of their own, and each contact across a periodic
face as two single .fstat rows, one from each real particle, naming the other's ghost, with the
contact point on the writer's side (``BaseInteraction::writeToFStat``; the row of a ghost is not
written, ``getPeriodicFromParticle() == nullptr``).

Read with ``periodic="xz"`` (or the .restart file's PeriodicBoundary lines) it must give the
stress LAMMPS's own dumps give, for every formula."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from reader_contract import same_stresses

PEER = Path(__file__).resolve().parent / "data" / "lammps_peer"
EXE = str(Path(sys.executable).with_name("stressgrid"))
RHO = 2650.0


@pytest.fixture(scope="module")
def lammps():
    return sg.read(str(PEER / "atoms.150000.%.dump.gz"), contacts=str(PEER / "pairs.150000.%.dump.gz"),
                   walls=str(PEER / "walls.150000.%.dump.gz"), input=PEER / "in.periodic")


def _g(v):
    return " ".join(f"{float(a):.15g}" for a in np.atleast_1d(v))


def _unit_perp(n):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t = np.cross(n, a)
    return t / np.linalg.norm(t)


def render(snap, folder, restart=True):
    """``run.data``, ``run.fstat`` (and ``run.restart``) of ``snap`` as serial MercuryDPM writes a
    run periodic in x and z."""
    lo, hi = (np.asarray(v) for v in snap.meta["domain"])
    L = hi - lo
    axes = (0, 2)
    x, r = snap.x, snap.semi[:, 0]
    n = len(x)
    cut = 2.5 * r.max()
    rows, ghost_at = [], {}           # ghost_at[(real, shift)] = its .data row
    for p in range(n):
        rows.append((x[p], p))
    for p in range(n):
        near = [[0] + ([1] if x[p, a] < lo[a] + cut else []) + ([-1] if x[p, a] > hi[a] - cut
                                                                 else []) for a in axes]
        for sx, sz in itertools.product(*near):
            if (sx, sz) == (0, 0):
                continue
            shift = np.array([sx * L[0], 0.0, sz * L[2]])
            ghost_at[(p, sx, sz)] = len(rows)
            rows.append((x[p] + shift, p))
    t = 0.3
    data = [f"{len(rows)} {t:.15g} {_g(lo)} {_g(hi)} "]
    for pos, p in rows:
        data.append(f"{_g(pos)} {_g(snap.v[p])} {r[p]:.10g} 0 0 0 {_g(snap.w[p])} 0")
    fstat = [f"# {t:.15g} 1", f"# {_g(lo)} {_g(hi)}", f"# {r.min():.10g} {r.max():.10g} 0 0 0 0"]

    def row(P, I, cp, f_on_P, nrm):
        fn = float(f_on_P @ nrm)
        ft_vec = f_on_P - fn * nrm
        ft = float(np.linalg.norm(ft_vec))
        tan = ft_vec / ft if ft > 0 else _unit_perp(nrm)
        fstat.append(f"{t:.15g} {P} {I} {_g(cp)} 1e-06 0 {fn:.15g} {ft:.15g} {_g(nrm)} "
                     f"{_g(tan)}")

    crossing = 0
    for c in range(snap.n_contacts):
        i, j = int(snap.contact_i[c]), int(snap.contact_j[c])
        f_i = snap.contact_force[c]
        d = x[j] - x[i]
        img = np.round(d / np.where(L > 0, L, 1.0)) * np.array([1, 0, 1])
        cp_i = x[i] + snap.min_image((snap.contact_point[c] - x[i])[None])[0]
        if not img.any():
            P, I = min(i, j), max(i, j)
            f_P = f_i if P == i else -f_i
            nrm = (x[P] - x[I]) / np.linalg.norm(x[P] - x[I])
            row(P, I, cp_i, f_P, nrm)
            row(I, P, cp_i, -f_P, -nrm)
            continue
        crossing += 1
        for P, I, f_P in ((i, j, f_i), (j, i, -f_i)):
            s = -np.round((x[I] - x[P]) / np.where(L > 0, L, 1.0))
            g = ghost_at[(I, int(s[0]), int(s[2]))]
            xg = x[I] + s * L * np.array([1, 0, 1])
            cp = x[P] + snap.min_image((snap.contact_point[c] - x[P])[None])[0]
            row(P, g, cp, f_P, (x[P] - xg) / np.linalg.norm(x[P] - xg))
    for w in range(snap.n_wall_contacts):
        p = int(snap.wall_i[w])
        f = snap.wall_force[w]
        nrm = np.array([0.0, -1.0, 0.0])            # written flipped: -(fn n + ft t) on p
        row(p, -1, snap.wall_point[w], -f, nrm)
    (folder / "run.data").write_text("\n".join(data) + "\n")
    (folder / "run.fstat").write_text("\n".join(fstat) + "\n")
    if restart:
        (folder / "run.restart").write_text(
            "restart_version 1.0 name run\n"
            f"PeriodicBoundary id 0 normal 1 0 0 scaleFactor 1 distanceLeft {lo[0]:.15g} "
            f"distanceRight {hi[0]:.15g} shift {L[0]:.15g} 0 0\n"
            f"PeriodicBoundary id 1 normal 0 0 1 scaleFactor 1 distanceLeft {lo[2]:.15g} "
            f"distanceRight {hi[2]:.15g} shift 0 0 {L[2]:.15g}\n")
    return len(rows) - n, crossing


def test_periodic_ghosts_are_the_real_contacts(lammps, tmp_path):
    n_ghosts, crossing = render(lammps, tmp_path)
    assert n_ghosts > 30 and crossing > 30
    read = dict(density=RHO, gravity=(0.0, -9.81, 0.0))
    for snap in (sg.read(tmp_path / "run.data", contacts=tmp_path / "run.fstat", **read),
                 sg.read(tmp_path / "run.data", contacts=tmp_path / "run.fstat", periodic="xz",
                         **read)):
        assert snap.n_particles == lammps.n_particles
        assert snap.n_contacts == lammps.n_contacts
        assert snap.meta["periodic"] == (True, False, True)
        assert snap.meta["source"]["periodic_ghost_rows"] == n_ghosts
        np.testing.assert_allclose(snap.mass.sum(), lammps.mass.sum(), rtol=1e-9)
        same_stresses(snap, lammps, 1e-8)


def test_without_the_periodic_axes_the_ghost_rows_are_refused(lammps, tmp_path):
    render(lammps, tmp_path, restart=False)
    with pytest.raises(sg.InputError, match=r"no mirror row.*periodic='x'.*--periodic"):
        sg.read(tmp_path / "run.data", contacts=tmp_path / "run.fstat", density=RHO)
    with pytest.raises(sg.InputError, match="expected the periodic axes"):
        sg.read(tmp_path / "run.data", contacts=tmp_path / "run.fstat", density=RHO,
                periodic="xw")


def test_a_ghost_without_its_real_particle_is_named(lammps, tmp_path):
    render(lammps, tmp_path)
    lines = (tmp_path / "run.data").read_text().splitlines()
    w = lines[-1].split()
    w[1] = repr(float(w[1]) + 1e-3)                    # move the last ghost off its image
    lines[-1] = " ".join(w)
    (tmp_path / "run.data").write_text("\n".join(lines) + "\n")
    with pytest.raises(sg.InputError, match=rf"run.data, line {len(lines)}: .*periodic ghost without"):
        sg.read(tmp_path / "run.data", contacts=tmp_path / "run.fstat", density=RHO)


def test_cli_periodic_flag(lammps, tmp_path):
    render(lammps, tmp_path, restart=False)
    r = subprocess.run([EXE, "info", str(tmp_path / "run.data"), "--contacts",
                        str(tmp_path / "run.fstat"), "--density", "2650", "--periodic", "x,z",
                        "--gravity", "0,-9.81,0"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "periodic (True, False, True)" in r.stdout
