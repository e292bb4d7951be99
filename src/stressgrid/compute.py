"""The public stress computations: one region, a grid, a comparison of formulas, a sweep."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from . import _kernels as K
from .errors import ArgumentTypeError, InputError
from .field import COMPONENTS, StressField
from .formulas import one_formula, resolve_formulas
from .geometry import Box, Grid, Region, _vec3, show
from .measures import asymmetry, rai
from .snapshot import Snapshot
from .stream import FrameStream
from .sums import partial_sums, sides

__all__ = ["stress", "kinetic_stress", "grid_stress", "compare", "sweep", "default_region",
           "region_counts", "particle_stress", "series"]


def default_region(snap) -> Box:
    """The region of a stress when none is given: the box (in m) spanning the particles'
    extent, each centroid ± its radius (an ellipsoid's bounding box)."""
    return Box(*snap.extent())


def _region(snap, region):
    if region is None:
        return default_region(snap)
    if isinstance(region, (Box, Region)):
        return region
    if isinstance(region, Grid):
        raise InputError("region: got a Grid; use grid_stress() for a grid of cells")
    try:
        lo, hi = region
        return Box(lo, hi)
    except InputError:
        raise
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"region: got {show(region)}, expected a Box, a Region or "
                                f"(lo, hi)") from None


def _volume(volume):
    if volume is None:
        return None
    try:
        v = float(volume)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"volume: got {show(volume)}, expected a positive number "
                                f"(m^3)") from None
    if isinstance(volume, bool) or not (np.isfinite(v) and v >= np.finfo(float).tiny):
        raise InputError(f"volume: got {show(volume)}, expected a positive, finite number "
                         f"(m^3) of at least {np.finfo(float).tiny:.3g}")
    return v


def _check_snapshot(snap, name="snap"):
    """The Snapshot to take extents from (a FrameStream's base), after checking it."""
    if isinstance(snap, FrameStream):
        snap = snap.base
    if not isinstance(snap, Snapshot):
        hint = " (read a file with stressgrid.read(path) first)" \
            if isinstance(snap, (str, bytes)) or hasattr(snap, "__fspath__") else ""
        raise ArgumentTypeError(f"{name}: got {show(snap)}, expected a stressgrid.Snapshot"
                                f"{hint}")
    if snap.n_particles == 0:
        src = dict(snap.meta).get("source") or {}
        files = src.get("files") or []
        where = f"{files[0]}" + (f" (timestep {snap.meta['step']})" if snap.meta.get("step")
                                 is not None else "") if files else name
        raise InputError(f"{where}: the frame holds no particles (its stress is undefined)")
    return snap


def _finite(sigma, what):
    """Refuse a tensor that overflowed (never print inf or NaN as a stress)."""
    if not np.all(np.isfinite(sigma)):
        raise InputError(f"{what}: the stress is not finite (the sums overflowed: forces, "
                         f"lengths or 1/volume too large)")
    return sigma


def _span(lo, hi):
    return f"[{', '.join(f'{v:g}' for v in lo)}] .. [{', '.join(f'{v:g}' for v in hi)}]"


def _not_empty(ps, reg):
    if ps.count.sum() == 0:
        where = _span(reg.lo, reg.hi) if isinstance(reg, Box) else \
            f"'{getattr(reg, 'name', 'region')}'"
        raise InputError(f"region {where} holds no particles (its stress is undefined)")


def stress(snap, formula, region=None, *, volume=None, origin=(0.0, 0.0, 0.0), kinematics="auto",
           comm=None):
    """Average stress tensor of one formula over one region (docs/formulas.md).

    Parameters
    ----------
    snap : Snapshot
    formula : str
        One of :data:`stressgrid.FORMULAS`.
    region : Box, Region or (lo, hi), optional
        Default: the box spanning the particles' extent.
    volume : float, optional
        Overrides the region's volume V.
    origin : 3 floats
        Origin o of Drescher's and De Saxcé's formulas.
    kinematics : "auto", "data" or "derived"
    comm : mpi4py communicator, optional
        Split the frame's contacts over the ranks (see :func:`stressgrid.partial_sums`); every
        rank gets the result, bitwise the same whatever the number of ranks.

    Returns
    -------
    (3, 3) array in Pa, force index first, tension positive. The kinetic (streaming) term is
    apart: :func:`kinetic_stress`.

    Examples
    --------
    >>> import stressgrid as sg
    >>> snap = sg.examples.two_spheres()
    >>> sg.stress(snap, "bagi", volume=8.0)[0, 0]
    np.float64(-1.25)
    """
    base = _check_snapshot(snap)
    name = one_formula(formula)
    reg = _region(base, region)
    v = _volume(volume)
    ps = partial_sums(snap, reg, origin=origin, formulas=(name,), kinematics=kinematics,
                      comm=comm)
    _not_empty(ps, reg)
    return _finite(ps.sigma(name, volume=v)[0], name)


def kinetic_stress(snap, region=None, *, volume=None, comm=None):
    """The kinetic (streaming) stress ``-(1/V) sum m v' (x) v'`` of the particles in a region,
    ``v'`` the velocity about the region's mass-weighted mean (docs/formulas.md), (3, 3) in Pa; the
    formulas' stress does not include it."""
    base = _check_snapshot(snap)
    reg = _region(base, region)
    v = _volume(volume)
    ps = partial_sums(snap, reg, formulas=("bagi",), kinetic=True, contact_terms=False,
                      comm=comm)
    _not_empty(ps, reg)
    return _finite(ps.kinetic(volume=v)[0], "kinetic")


def _grid(snap, shape, bounds):
    if isinstance(shape, Grid):
        return shape
    if bounds is None:
        lo, hi = snap.extent()
    else:
        try:
            lo, hi = bounds
        except (TypeError, ValueError):
            raise InputError(f"bounds: got {show(bounds)}, expected (lo, hi)") from None
    return Grid(lo, hi, shape)


def grid_stress(snap, formula=None, shape=None, bounds=None, *, formulas=None,
                origin=(0.0, 0.0, 0.0), kinematics="auto", kinetic=False, comm=None, whole=False):
    """Stress in every cell of a grid.

    Parameters
    ----------
    snap : Snapshot or FrameStream
    formula : str
        One of :data:`stressgrid.FORMULAS`: gives one :class:`StressField`.
    shape : (nx, ny, nz) or Grid
    bounds : (lo, hi), optional
        The grid's box in m. Default: the particles' extent.
    formulas : "all" or sequence of str, instead of ``formula``
        Several formulas computed in one pass: gives a dict name -> StressField. (A list or
        "all" given as ``formula`` still works, with a DeprecationWarning.)
    origin : 3 floats
        Origin o of Drescher's and De Saxcé's formulas, in m.
    kinematics : "auto", "data" or "derived"
    kinetic : bool
        Also sum the kinetic (streaming) term: each field's ``kinetic`` array.
    comm : mpi4py communicator, optional
        Split one frame's contacts over the ranks (``mpiexec -n P``): each sums its share of the
        contact blocks, and every rank gets the whole field, bitwise the same whatever P (see
        :func:`stressgrid.partial_sums`).
    whole : bool
        Also the stress of the grid's box as one region, from the same pass over the contacts
        (one read of a stream): each field's ``whole`` attribute, a (3, 3) array. The additive
        formulas give the volume-weighted mean of the cells (``field.total()``) to round-off.

    Returns
    -------
    StressField, or dict of name -> StressField
        One formula gives one field, several give a dict. Stresses are in Pa, force index
        first, tension positive.

    Examples
    --------
    >>> import stressgrid as sg
    >>> snap = sg.examples.random_assembly(200, seed=3)
    >>> field = sg.grid_stress(snap, "bagi", (2, 2, 2))
    >>> field.sigma.shape
    (2, 2, 2, 3, 3)
    >>> import numpy as np
    >>> bool(np.allclose(field.total(), sg.stress(snap, "bagi")))
    True
    """
    base = _check_snapshot(snap)
    single, names = _one_or_several(formula, formulas)
    if shape is None:
        raise ArgumentTypeError("shape: got None, expected (nx, ny, nz) or a Grid")
    grid = _grid(base, shape, bounds)
    targets = [grid, Box(grid.lo, grid.hi)] if whole else [grid]
    ps, *box = partial_sums(snap, targets, origin=origin, formulas=names,
                            kinematics=kinematics, kinetic=kinetic, comm=comm)
    if ps.count.sum() == 0:
        raise InputError(f"grid bounds {_span(grid.lo, grid.hi)}: no particle is inside")
    fields = {n: StressField(ps, n, kinetic=kinetic) for n in names}
    for n, f in fields.items():
        _finite(f.sigma, n)
        f.whole = _finite(box[0].sigma(n)[0], n) if whole else None
    return fields[names[0]] if single else fields


def _one_or_several(formula, formulas):
    """(True, [name]) for one formula, (False, names) for several; the old spelling of several
    (a list or "all" as ``formula``) warns."""
    if formulas is not None:
        if formula is not None:
            raise ArgumentTypeError("formula and formulas: got both, expected one of them")
        return False, resolve_formulas(formulas)
    if formula is None:
        raise ArgumentTypeError("formula: got None, expected a formula name (or formulas=[...] "
                                "for several)")
    if isinstance(formula, str) and formula != "all":
        return True, [one_formula(formula)]
    warnings.warn("grid_stress(snap, [names] or 'all', ...) is deprecated; use "
                  "grid_stress(snap, shape=..., formulas=...)", DeprecationWarning, stacklevel=3)
    return False, resolve_formulas(formula)


def particle_stress(snap) -> np.ndarray:
    """Bagi's stress of each particle, ``(n, 3, 3)`` in Pa (tension positive): ``(1/V_p) sum_c f ⊗ (x^c - x_p)`` over the
    particle's contacts (walls included), ``V_p`` its own volume. The volume-weighted sum over
    the particles of a region is ``V`` times the region's Bagi stress
    (docs/formulas.md, Ownership)."""
    n = snap.n_particles
    buf = np.zeros((n, K.WIDTH))
    cells = np.arange(n, dtype=np.int64)
    normal = snap.normal if snap.normal is not None else np.zeros((0, 3))
    sides(cells, np.ones(n, np.bool_), snap.x, snap.contact_i, snap.contact_j, snap.contact_point,
          snap.contact_force, normal, snap.normal is not None, snap.wall_i, snap.wall_point,
          snap.wall_force, np.zeros(3), snap.period, buf)
    return K.combine(buf, K.BAGI, np.ascontiguousarray(snap.volume_p))


def region_counts(sums) -> dict:
    """Particle and contact counts of a one-cell PartialSums."""
    return {"particles": int(round(sums.count.sum())),
            "internal": int(round(sums.n_internal.sum())),
            "external": int(round(sums.n_external.sum())), "wall": int(round(sums.n_wall.sum()))}


def compare(snap, formulas="all", region=None, *, volume=None, origin=(0.0, 0.0, 0.0),
            kinematics="auto", comm=None):
    """One table: formula × the 9 components, RAI and the axis-independent asymmetry (fractions).

    The components ``s_xx`` .. ``s_zz`` are in Pa (force index first, tension positive), RAI
    and the asymmetry are fractions.

    Examples
    --------
    >>> import stressgrid as sg
    >>> table = sg.compare(sg.examples.two_spheres(), volume=8.0)
    >>> float(table.loc["weber", "s_xx"])
    -1.25
    """
    base = _check_snapshot(snap)
    names = resolve_formulas(formulas)
    reg = _region(base, region)
    v = _volume(volume)
    ps = partial_sums(snap, reg, origin=origin, formulas=names, kinematics=kinematics,
                      comm=comm)
    _not_empty(ps, reg)
    rows = []
    for n in names:
        s = _finite(ps.sigma(n, volume=v)[0], n)
        row = {"formula": n}
        row.update({"s_" + c: s.ravel()[k] for k, c in enumerate(COMPONENTS)})
        row["rai"] = float(rai(s))
        row["asymmetry"] = float(asymmetry(s))
        rows.append(row)
    table = pd.DataFrame(rows).set_index("formula")
    table.attrs["volume"] = v if v is not None else float(ps.cell_volume[0])
    table.attrs["counts"] = region_counts(ps)
    if isinstance(reg, Box):
        table.attrs["region"] = (reg.lo.tolist(), reg.hi.tolist())
    return table


def _probe_points(grid_bounds, probes):
    lo, hi = grid_bounds
    if isinstance(probes, str):
        if probes != "center":
            raise InputError(f"probes: got {show(probes)}, expected 'center' or points (x, y, z)")
        return np.asarray([(lo + hi) / 2.0])
    pts = np.asarray(probes, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"probes: got shape {pts.shape}, expected points of 3 coordinates")
    return pts


def sweep(snap, formula, shapes, bounds=None, *, probes="center", origin=(0.0, 0.0, 0.0),
          kinematics="auto", comm=None):
    """Grid-resolution sweep (the paper's Table 7 and Fig. 16).

    For each grid shape, the stress of the cell that contains each probe point, the cell's
    size and counts, and a whole-region check: the relative difference between the
    volume-weighted sum of the cells and the stress of the whole region (zero to round-off for
    the additive formulas; Weber and Nicot differ).

    Returns a tidy DataFrame, one row per (shape, probe), stresses in Pa (tension positive).
    """
    base = _check_snapshot(snap)
    name = one_formula(formula)
    if isinstance(shapes, (str, bytes)) or isinstance(shapes, Grid):
        raise ArgumentTypeError(f"shapes: got {show(shapes)}, expected a list of grid shapes "
                                f"such as [(1, 1, 1), (3, 3, 3)]")
    try:
        shapes = list(shapes)
    except TypeError:
        raise ArgumentTypeError(f"shapes: got {show(shapes)}, expected a list of grid "
                                f"shapes") from None
    if not shapes:
        raise InputError("shapes: the list is empty, expected one or more grid shapes")
    if bounds is None:
        lo, hi = base.extent()
    else:
        lo, hi = (_vec3(b, "bounds") for b in bounds)
    whole = stress(snap, name, region=Box(lo, hi), origin=origin, kinematics=kinematics,
                   comm=comm)
    pts = _probe_points((lo, hi), probes)
    rows = []
    for shape in shapes:
        grid = Grid(lo, hi, shape)
        field = grid_stress(snap, name, grid, origin=origin, kinematics=kinematics, comm=comm)
        total = field.total()
        scale = np.linalg.norm(whole)
        check = np.linalg.norm(total - whole) / scale if scale > 0 else 0.0
        for k, p in enumerate(pts):
            ix, iy, iz = grid.index_of(p)
            s = field.sigma[ix, iy, iz]
            row = {"shape": "x".join(str(n) for n in grid.shape), "nx": grid.shape[0],
                   "ny": grid.shape[1], "nz": grid.shape[2], "probe": k,
                   "px": p[0], "py": p[1], "pz": p[2], "ix": ix, "iy": iy, "iz": iz,
                   "cell_dx": grid.spacing[0], "cell_dy": grid.spacing[1],
                   "cell_dz": grid.spacing[2], "count": int(field.count[ix, iy, iz])}
            row.update({"s_" + c: s.ravel()[m] for m, c in enumerate(COMPONENTS)})
            row["rai"] = float(rai(s))
            row["whole_region_check"] = float(check)
            rows.append(row)
    out = pd.DataFrame(rows)
    out.attrs["formula"] = name
    out.attrs["whole_region_stress"] = whole
    return out


def series(frames, formula, shape, bounds=None, *, every=1, origin=(0.0, 0.0, 0.0),
           kinematics="auto", progress=None, on_field=None, jobs=1, comm=None):
    """Grid stress over the frames of a run (the paper's Section 8).

    Parameters
    ----------
    frames : a reader (``stressgrid.open``) or a sequence of Snapshots
    bounds : None | "follow" | "fixed" | (lo, hi)
        As in :func:`grid_stress`, the grid's box: ``None`` (or ``"follow"``) gives each frame's
        grid the extent of that frame's particles; ``"fixed"``: every grid spans the first frame
        used; or explicit bounds in m.
    every : int
        Use every k-th frame.
    progress : callable, optional
        Called once per frame done (e.g. a progress bar's ``update``).
    on_field : callable, optional
        Called with ``(frame_index, snapshot, field)`` for each frame (e.g. to draw it); with
        ``jobs`` or ``comm`` it runs in the process that computed the frame.
    jobs : int
        Frames computed by this many processes of this machine (forked; each uses one thread).
    comm : mpi4py communicator, optional
        Frames spread over its ranks (rank r takes every P-th frame from the r-th); the table
        is gathered on rank 0, and the other ranks return None.

    Returns
    -------
    pandas.DataFrame
        A tidy table: one row per (frame, cell), in frame order, stresses in Pa (tension
        positive). It is bitwise the same whatever ``jobs``, the number of ranks and the number
        of threads.
    """
    name = one_formula(formula)
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"every: got {show(every)}, expected a positive integer")
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise InputError(f"jobs: got {show(jobs)}, expected a positive integer")
    indices = list(range(0, len(frames), int(every)))
    fixed = None
    if bounds is None:
        bounds = "follow"
    if not isinstance(bounds, str):
        fixed = tuple(_vec3(b, "bounds") for b in bounds)
    elif bounds not in ("follow", "fixed"):
        raise InputError(f"bounds: got {show(bounds)}, expected 'follow', 'fixed' or (lo, hi)")
    if bounds == "fixed" and indices:
        fixed = frames[indices[0]].extent()
    job = _SeriesJob(frames, name, shape, fixed, origin, kinematics, on_field)
    if comm is not None and comm.Get_size() > 1:
        rank, size = comm.Get_rank(), comm.Get_size()
        mine, error = [], None
        try:
            for k in indices[rank::size]:
                mine.append((k, job(k)))
                if progress is not None:
                    progress()
        except InputError as exc:
            error = str(exc)
        except Exception as exc:        # a bug on one rank: still end every rank together
            error = f"rank {rank}: {type(exc).__name__}: {exc}"
        # every rank learns of a failure before the gather (a failed rank must not leave the
        # others waiting in it)
        errors = [e for e in comm.allgather(error) if e is not None]
        if errors:
            raise InputError(errors[0])
        parts = comm.gather(mine, root=0)
        if rank != 0:
            return None
        tables = [t for _, t in sorted((kt for part in parts for kt in part),
                                       key=lambda kt: kt[0])]
    elif jobs > 1 and len(indices) > 1:
        tables = _series_processes(job, indices, jobs, progress)
    else:
        tables = []
        for k in indices:
            tables.append(job(k))
            if progress is not None:
                progress()
    out = pd.concat(tables, ignore_index=True)
    out.attrs["formula"] = name
    return out


class _SeriesJob:
    """One frame of a series: read, grid, stress, table (and the caller's on_field)."""

    def __init__(self, frames, name, shape, fixed, origin, kinematics, on_field):
        self.frames, self.name, self.shape, self.fixed = frames, name, shape, fixed
        self.origin, self.kinematics, self.on_field = origin, kinematics, on_field

    def __call__(self, k):
        snap = self.frames[k]
        grid = Grid(*(self.fixed if self.fixed is not None else snap.extent()), self.shape)
        field = grid_stress(snap, self.name, grid, origin=self.origin,
                            kinematics=self.kinematics)
        t = field.to_frame()
        t.insert(0, "frame", k)
        t.insert(1, "step", snap.meta.get("step"))
        t.insert(2, "time", snap.meta.get("time"))
        if self.on_field is not None:
            self.on_field(k, snap, field)
        return t


_JOB = None        # the series job a forked worker runs (inherited at fork)


def _series_worker(k):
    try:
        return _JOB(k)
    except InputError as exc:       # a plain InputError crosses the process boundary intact
        raise InputError(str(exc)) from None


def _series_worker_init():
    from .threads import set_threads

    set_threads(1)          # one thread a process: the processes are the parallelism


def _series_processes(job, indices, jobs, progress):
    """The frames on ``jobs`` forked processes, results in frame order. Forking shares the
    reader and the callbacks without pickling them; each worker runs one-thread kernels only."""
    import multiprocessing as mp

    global _JOB
    _JOB = job
    ctx = mp.get_context("fork")
    try:
        with ctx.Pool(min(jobs, len(indices)), initializer=_series_worker_init) as pool:
            tables = []
            for t in pool.imap(_series_worker, indices, chunksize=1):
                tables.append(t)
                if progress is not None:
                    progress()
    finally:
        _JOB = None
    return tables

