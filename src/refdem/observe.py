"""What a run shows: its state as stressgrid snapshots (gathered on rank 0, or this rank's
part for partial sums) and the in-run stress field of the case's [grid], through stressgrid's
public API only (``sg.Snapshot``, ``sg.partial_sums``, ``sg.StressField``)."""

from __future__ import annotations

import numpy as np

import stressgrid as sg

from .kernels import spheres as K

__all__ = ["output_rows", "snapshot_of", "local_snapshot", "grid_bounds", "stress_field",
           "grid_rows", "cg_field", "cg_rows"]


def output_rows(sim):
    """This rank's part of the output (its owned particles, the contacts whose lower-gid
    particle it owns, its wall contacts), as float64 rows."""
    st, pl = sim.state, sim.pairs
    n = st.nown
    a = st.F[:n] / st.mass[:n, None]
    dw = sim.model.angular_acceleration(st)
    cols = [st.gid[:n, None].astype(float), st.x[:n], st.v[:n], st.w[:n], a, dw,
            st.mass[:n, None], st.radius[:n, None]]
    if st.ellipsoid:
        cols += [st.semi[:n], st.q[:n]]
    prow = np.concatenate(cols, axis=1)
    npair, nwall = int(sim.counts[K.C_PAIRS]), int(sim.counts[K.C_WALLS])
    ra, rb = pl.rec.a[:npair], pl.rec.b[:npair]
    keep = ra < n
    crow = np.concatenate([st.gid[ra[keep], None].astype(float),
                           st.gid[rb[keep], None].astype(float),
                           pl.rec.point[:npair][keep], pl.rec.force[:npair][keep]], axis=1)
    wi = pl.rec_w.a[:nwall]
    wrow = np.concatenate([st.gid[wi, None].astype(float),
                           pl.rec_w.b[:nwall, None].astype(float),
                           pl.rec_w.point[:nwall], pl.rec_w.force[:nwall]], axis=1)
    return prow, crow, wrow


def snapshot_of(sim, rows):
    """The gathered Snapshot of every rank's ``output_rows`` (on rank 0; None elsewhere)."""
    prow, crow, wrow = (sim.dom.gather_rows(r) for r in rows)
    if sim.rank != 0:
        return None
    ellipsoid = sim.state.ellipsoid
    prow = prow[np.argsort(prow[:, 0], kind="stable")]
    crow = crow[np.lexsort((crow[:, 1], crow[:, 0]))]
    wrow = wrow[np.lexsort((wrow[:, 1], wrow[:, 0]))]
    p = {"id": prow[:, 0].astype(np.int64)}
    names = ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "ax", "ay", "az", "dwx",
             "dwy", "dwz", "mass", "radius")
    if ellipsoid:
        names = names + ("a", "b", "c", "q0", "q1", "q2", "q3")
        prow[:, 21:25] /= np.linalg.norm(prow[:, 21:25], axis=1)[:, None]
    for k, name in enumerate(names):
        p[name] = prow[:, 1 + k]
    if ellipsoid:
        del p["radius"]                 # the semi-axes say it
    contacts = {"i": crow[:, 0].astype(np.int64), "j": crow[:, 1].astype(np.int64)}
    walls = {"i": wrow[:, 0].astype(np.int64),
             "wall": np.array(sim.walls.names, dtype=object)[wrow[:, 1].astype(np.int64)]}
    for k, name in enumerate(("cx", "cy", "cz", "fx", "fy", "fz")):
        contacts[name] = crow[:, 2 + k]
        walls[name] = wrow[:, 2 + k]
    return sg.Snapshot(p, contacts, walls, gravity=sim.gravity, time=sim.time,
                       step=sim.step, walls=True, domain=sim.domain_box(),
                       periodic=tuple(sim.cell.on),
                       source={"format": "refdem", "case": sim.case.source})


def local_snapshot(sim) -> sg.Snapshot:
    """This rank's owned particles and ghosts with every contact it computed (for
    ``stressgrid.partial_sums(..., owned=...)``); the ghosts' accelerations are zero. In a
    periodic run a particle may be here twice (owned and an image, or two images): the first
    row of each id is kept, and the snapshot's periodic cell gives the branch vectors."""
    st, pl = sim.state, sim.pairs
    nloc, n = len(st.gid), st.nown
    keep = slice(None)
    if sim.cell.periodic:
        keep = np.sort(np.unique(st.gid, return_index=True)[1])
    acc = np.zeros((nloc, 3))
    dw = np.zeros((nloc, 3))
    acc[:n] = st.F[:n] / st.mass[:n, None]
    dw[:n] = sim.model.angular_acceleration(st)
    p = {"id": st.gid[keep], "mass": st.mass[keep]}
    if st.ellipsoid:
        for k, c in enumerate("abc"):
            p[c] = st.semi[keep, k]
        q = st.q[keep] / np.linalg.norm(st.q[keep], axis=1)[:, None]
        for k in range(4):
            p[f"q{k}"] = q[:, k]
    else:
        p["radius"] = st.radius[keep]
    for a, c in enumerate("xyz"):
        p[c] = st.x[keep, a]
        p["v" + c] = st.v[keep, a]
        p["w" + c] = st.w[keep, a]
        p["a" + c] = acc[keep, a]
        p["dw" + c] = dw[keep, a]
    npair, nwall = int(sim.counts[K.C_PAIRS]), int(sim.counts[K.C_WALLS])
    ra, rb = pl.rec.a[:npair], pl.rec.b[:npair]
    pick = slice(None)
    if sim.cell.periodic:
        # a contact between two owned particles across a face is computed twice (each with
        # the other's image): kept once, as the first particle's
        owned_id = np.isin(st.gid[ra], st.gid[:n])
        pick = (ra < n) | ((rb < n) & ~owned_id)
        ra, rb = ra[pick], rb[pick]
    contacts = {"i": st.gid[ra], "j": st.gid[rb]}
    wi = pl.rec_w.a[:nwall]
    walls = {"i": st.gid[wi],
             "wall": np.array(sim.walls.names, dtype=object)[pl.rec_w.b[:nwall]]}
    for a, c in enumerate("xyz"):
        contacts["c" + c] = pl.rec.point[:npair, a][pick]
        contacts["f" + c] = pl.rec.force[:npair, a][pick]
        walls["c" + c] = pl.rec_w.point[:nwall, a]
        walls["f" + c] = pl.rec_w.force[:nwall, a]
    return sg.Snapshot(p, contacts, walls, gravity=sim.gravity, time=sim.time,
                       step=sim.step, walls=True, domain=sim.domain_box(),
                       periodic=tuple(sim.cell.on))


def grid_bounds(sim):
    """The [grid]'s bounds: the container, or the particles' current extent (collective)."""
    if sim.case.grid.bounds == "container":
        return sim.domain_box()
    st = sim.state
    n = st.nown
    return sim.dom.bounding_box(st.x[:n], st.radius[:n])


def stress_field(sim, formula=None) -> sg.StressField:
    """The [grid]'s stress now, every rank summing its own particles (its ghosts' and walls'
    contacts as external) and one Allreduce adding them (collective)."""
    g = sim.case.grid
    formula = formula or g.formula
    lo, hi = grid_bounds(sim)
    grid = sg.Grid(lo, hi, g.shape)
    snap, owned = _owned_snapshot(sim)
    ps = sg.partial_sums(snap, grid, formulas=[formula], owned=owned)
    sim.dom.allreduce_sum(ps.buffer)
    return sg.StressField(ps, formula)


def grid_rows(sim):
    """The [grid]'s field now as table rows with the step and time (rank 0; [] elsewhere)."""
    field = stress_field(sim)
    return _rows(sim, field.to_frame) if sim.rank == 0 else []


def _owned_snapshot(sim):
    """This rank's snapshot and the mask of its owned particles (the first rows)."""
    snap = local_snapshot(sim)
    owned = np.zeros(snap.n_particles, np.bool_)
    owned[:sim.state.nown] = True
    return snap, owned


def _rows(sim, table):
    """``table()`` with the step and time in front, as records."""
    t = table()
    t.insert(0, "step", sim.step)
    t.insert(1, "time", sim.time)
    return t.to_dict("records")


def cg_field(sim) -> sg.CGField:
    """The [grid]'s coarse-grained fields now (its kernel and width, a point at each cell
    centre): every rank sums its own particles, their wall contacts and half of each contact
    it holds (both ranks of a contact across blocks hold it), and one Allreduce adds them
    (collective). Periodic axes take the cell's bounds."""
    g = sim.case.grid
    lo, hi = (np.array(b, float) for b in grid_bounds(sim))
    if sim.cell.periodic:
        dlo, dhi = sim.domain_box()
        on = np.asarray(sim.cell.on, bool)
        lo = np.where(on, dlo, lo)
        hi = np.where(on, dhi, hi)
    snap, owned = _owned_snapshot(sim)
    mesh = sg.CGMesh(lo, hi, g.dims, shape=g.shape)
    sums = sg.cg_sums(snap, mesh, kernel=g.kernel, width=g.width, owned=owned)
    sim.dom.allreduce_sum(sums.buffer)
    return sums.field()


def cg_rows(sim, field=None):
    """The coarse-grained fields now (``field``, or :func:`cg_field`'s; collective) as table
    rows with the step and time (rank 0; [] elsewhere)."""
    field = cg_field(sim) if field is None else field
    return _rows(sim, field.profile) if sim.rank == 0 else []
