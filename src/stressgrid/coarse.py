"""Coarse-graining: smooth continuum fields of one frame (or of frames averaged in time), from a
kernel whose width sets the resolution, independently of the output mesh.

With a kernel ``phi`` of unit integral (docs/coarse-graining.md):

- mass density ``rho(r) = Σ_i m_i phi(r - x_i)``; momentum density ``p = Σ_i m_i v_i phi``;
  velocity ``V = p / rho``;
- kinetic stress ``-Σ_i m_i v'_i ⊗ v'_i phi(r - x_i)`` with ``v'_i = v_i - V(r)``;
- contact stress ``-Σ_c f_c ⊗ ∫ phi(r - y) dy`` along each contact's branch path from the centre
  of j to the contact point and on to the centre of i (``f_c`` the force on i), and for a wall
  contact along the path from its contact point to the centre of the particle;
- the wall interaction force density ``t(r) = Σ_w f_w phi(r - c_w)`` and the body force density
  ``rho g``.

They satisfy the balance of momentum ``∂p/∂t + ∇·(rho V V) = ∇·sigma + rho g + t`` exactly,
where ``sigma`` is the kinetic plus the contact stress. Stress is in Pa, force index first,
tension positive (as the box formulas).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pandas as pd

from . import _cg_kernels as K
from .errors import ArgumentTypeError, InputError
from .geometry import Box, _vec3, show, wrap_into

__all__ = ["CGMesh", "CGSums", "CGField", "coarse_grain", "cg_sums", "coarse_grain_frames",
           "KERNELS", "DIMS", "kernel_value"]

KERNELS = ("lucy", "gaussian", "heaviside")
DIMS = ("xyz", "xy", "xz", "yz", "x", "y", "z", "0")
_AXES = "xyz"


def _dims(dims) -> np.ndarray:
    if not isinstance(dims, str) or dims not in DIMS:
        raise InputError(f"dims: got {show(dims)}, expected one of {', '.join(DIMS)} (the axes "
                         f"the fields vary along; the others are averaged over the bounds)")
    return np.array([ax in dims for ax in _AXES])


def _normalisation(kind: str, d: int, c: float, w: float) -> float:
    """The factor A making the kernel integrate to 1 over ``d`` dimensions."""
    if d == 0:
        return 1.0
    if kind == "lucy":
        return {1: 5.0 / (4.0 * c), 2: 5.0 / (math.pi * c * c),
                3: 105.0 / (16.0 * math.pi * c ** 3)}[d]
    ball = {1: 2.0 * c, 2: math.pi * c * c, 3: 4.0 / 3.0 * math.pi * c ** 3}[d]
    if kind == "heaviside":
        return 1.0 / ball
    k = c / w
    gauss = {1: w * math.sqrt(2.0 * math.pi) * math.erf(k / math.sqrt(2.0)),
             2: 2.0 * math.pi * w * w * (1.0 - math.exp(-0.5 * k * k)),
             3: (2.0 * math.pi) ** 1.5 * w ** 3 * (
                 math.erf(k / math.sqrt(2.0))
                 - math.sqrt(2.0 / math.pi) * k * math.exp(-0.5 * k * k))}[d]
    return 1.0 / (gauss - math.exp(-0.5 * k * k) * ball)


class _Kernel:
    """A kernel's name, support radius ``cutoff`` (m), Gaussian standard deviation ``w``, and
    normalisation in the kept dimensions."""

    def __init__(self, name, width, cutoff, nkept):
        if not isinstance(name, str) or name not in KERNELS:
            raise InputError(f"kernel: got {show(name)}, expected one of {', '.join(KERNELS)}")
        width = _positive(width, "width")
        if name == "gaussian":
            cutoff = 3.0 * width if cutoff is None else _positive(cutoff, "cutoff")
            if cutoff <= width:
                raise InputError(f"cutoff: got {cutoff:g}, expected more than the width "
                                 f"{width:g} for a Gaussian kernel (default 3 widths)")
        elif cutoff is not None:
            raise InputError(f"cutoff: the {name} kernel's width is its cutoff radius; give "
                             f"width only")
        else:
            cutoff = width
        self.name = name
        self.kind = K.KINDS[name]
        self.width = width
        self.cutoff = float(cutoff)
        self.sd = width if name == "gaussian" else cutoff
        self.nkept = int(nkept)
        self.A = _normalisation(name, self.nkept, self.cutoff, self.sd)


def kernel_value(kernel, width, q, dims="xyz", cutoff=None) -> np.ndarray:
    """The kernel's value (1/m^d) at distances ``q`` (m), normalised in ``len(dims)``
    dimensions."""
    kept = _dims(dims)
    ker = _Kernel(kernel, width, cutoff, int(kept.sum()))
    q = np.asarray(q, float)
    return np.array([K.phi(ker.kind, float(v) ** 2, ker.cutoff, ker.sd, ker.A)
                     for v in q.ravel()]).reshape(q.shape)


def _positive(value, name) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name}: got {show(value)}, expected a positive length "
                                f"(m)") from None
    if isinstance(value, bool) or not (np.isfinite(v) and v > 0):
        raise InputError(f"{name}: got {show(value)}, expected a positive, finite length (m)")
    return v


class CGMesh:
    """Where coarse-grained fields are evaluated.

    Either a mesh: ``shape`` points per kept axis at the centres of the cells of the box
    ``[lo, hi]`` (1 on the averaged axes), or given ``points`` (m, 3). On the averaged axes
    (those not in ``dims``) the fields are averages over ``[lo, hi]``.
    """

    def __init__(self, lo, hi, dims="xyz", shape=None, points=None):
        self.dims = dims
        self.kept = _dims(dims)
        self.lo = _vec3(lo, "bounds lo")
        self.hi = _vec3(hi, "bounds hi")
        if not np.all(self.hi > self.lo):
            raise InputError(f"bounds: hi {self.hi.tolist()} must exceed lo "
                             f"{self.lo.tolist()} on every axis")
        if (shape is None) == (points is None):
            raise ArgumentTypeError("give a mesh shape or points (one of them)")
        self.points = None
        if points is not None:
            pts = np.ascontiguousarray(points, dtype=np.float64)
            if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
                raise InputError(f"points: got shape {pts.shape}, expected (m, 3) with m >= 1")
            if not np.all(np.isfinite(pts)):
                row = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
                raise InputError(f"points: row {row} is {pts[row].tolist()}, expected finite "
                                 f"coordinates (m)")
            self.points = pts
            self.shape = (len(pts),)
        else:
            self.shape = self._mesh_shape(shape)

    def _mesh_shape(self, shape) -> tuple:
        kept = [ax for ax in range(3) if self.kept[ax]]
        if isinstance(shape, (int, np.integer)) and not isinstance(shape, bool):
            shape = [int(shape)] * len(kept)
        try:
            vals = [int(s) for s in shape]
            ok = all(float(s) == int(s) for s in shape)
        except (TypeError, ValueError):
            vals, ok = [], False
        if len(vals) == 3:
            full = vals
        elif len(vals) == len(kept) and ok:
            full = [1, 1, 1]
            for ax, n in zip(kept, vals):
                full[ax] = n
        else:
            full = None
        if not ok or full is None or any(n < 1 for n in full) or any(
                full[ax] != 1 for ax in range(3) if not self.kept[ax]):
            raise InputError(
                f"mesh: got {show(shape)}, expected {len(kept)} whole numbers >= 1 (points "
                f"along {', '.join(_AXES[a] for a in kept) or 'no axis'}), or 3 with 1 on the "
                f"averaged axes")
        if int(np.prod(full)) > 50_000_000:
            raise InputError(f"mesh: {show(tuple(full))} is {int(np.prod(full)):,} points, "
                             f"more than 50,000,000")
        return tuple(full)

    @property
    def n_points(self) -> int:
        return int(np.prod(self.shape))

    @property
    def spacing(self) -> np.ndarray:
        return (self.hi - self.lo) / np.asarray(self.shape if self.points is None else (1, 1, 1))

    @property
    def coordinates(self) -> np.ndarray:
        """The evaluation points, ``shape + (3,)`` (on an averaged axis: the middle of the
        bounds)."""
        if self.points is not None:
            return self.points
        axes = [self.lo[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a]
                for a in range(3)]
        g = np.meshgrid(*axes, indexing="ij")
        return np.stack(g, axis=-1)

    def averaged_volume(self) -> float:
        """The extent (m^(3-d)) the averaged axes are averaged over."""
        return float(np.prod([self.hi[a] - self.lo[a] for a in range(3) if not self.kept[a]]))

    def same(self, other) -> bool:
        return (isinstance(other, CGMesh) and self.dims == other.dims
                and self.shape == other.shape and np.array_equal(self.lo, other.lo)
                and np.array_equal(self.hi, other.hi)
                and (self.points is None) == (other.points is None)
                and (self.points is None or np.array_equal(self.points, other.points)))

    def bins(self, cutoff, period):
        """``(P, glo, h, nb, bin_start, bin_pts)``: the points and a bin structure over them
        (the mesh's own cells, or bins of at least the cutoff over given points)."""
        if self.points is None:
            P = self.coordinates.reshape(-1, 3).copy()
            n = self.n_points
            return (P, self.lo.copy(), self.spacing.copy(), np.array(self.shape, np.int64),
                    np.arange(n + 1, dtype=np.int64), np.arange(n, dtype=np.int64))
        P = self.points.copy()
        glo = np.zeros(3)
        h = np.ones(3)
        nb = np.ones(3, np.int64)
        for a in range(3):
            if not self.kept[a]:
                continue
            if period[a] > 0:
                glo[a] = self.lo[a]
                P[:, a] = wrap_into(P[:, a:a + 1], glo[a:a + 1], period[a:a + 1])[:, 0]
                nb[a] = max(1, int(period[a] // cutoff))
                h[a] = period[a] / nb[a]
            else:
                glo[a] = P[:, a].min()
                ext = P[:, a].max() - glo[a]
                nb[a] = max(1, min(int(ext // cutoff), 1 << 10))
                h[a] = ext / nb[a] if ext > 0 else cutoff
        idx = np.zeros(len(P), np.int64)
        for a in range(3):
            ia = np.clip(np.floor((P[:, a] - glo[a]) / h[a]).astype(np.int64), 0, nb[a] - 1)
            idx = idx * nb[a] + (ia if self.kept[a] else 0)
        order = np.argsort(idx, kind="stable")
        start = np.searchsorted(idx[order], np.arange(int(np.prod(nb)) + 1))
        return P, glo, h, nb, start.astype(np.int64), order.astype(np.int64)


def _bounds_of(snap, bounds):
    if bounds is None:
        dom = snap.meta.get("domain")
        if dom is not None:
            lo, hi = (np.asarray(v, float) for v in dom)
            elo, ehi = snap.extent()
            if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
                return lo, hi
            return np.where(np.isfinite(lo), lo, elo), np.where(np.isfinite(hi), hi, ehi)
        return snap.extent()
    if isinstance(bounds, Box):
        return bounds.lo, bounds.hi
    try:
        lo, hi = bounds
    except (TypeError, ValueError):
        raise InputError(f"bounds: got {show(bounds)}, expected (lo, hi)") from None
    return _vec3(lo, "bounds lo"), _vec3(hi, "bounds hi")


class CGSums:
    """Mergeable per-point sums of one coarse-graining (``buffer``: (n_points, NSLOT)).

    Sums over parts of a frame (MPI ranks, with ``owned``) add to the sums of the frame; sums
    of frames, scaled by weights and added, give a time average (:func:`coarse_grain_frames`).
    An MPI code reduces ``buffer`` with one ``Allreduce``.
    """

    def __init__(self, mesh, kernel, gravity, derivatives, buffer=None, time=None):
        self.mesh = mesh
        self.kernel = kernel
        self.gravity = np.asarray(gravity, float)
        self.derivatives = bool(derivatives)
        self.buffer = (np.zeros((mesh.n_points, K.NSLOT)) if buffer is None else buffer)
        self.time = time

    def _compatible(self, other):
        if not isinstance(other, CGSums):
            raise ArgumentTypeError(f"can only add CGSums, got {show(other)}")
        k1, k2 = self.kernel, other.kernel
        if not (self.mesh.same(other.mesh) and (k1.name, k1.width, k1.cutoff)
                == (k2.name, k2.width, k2.cutoff)):
            raise InputError("CGSums: cannot add sums of different meshes or kernels")

    def __add__(self, other):
        self._compatible(other)
        return CGSums(self.mesh, self.kernel, self.gravity,
                      self.derivatives and other.derivatives, self.buffer + other.buffer)

    def scaled(self, factor: float):
        """These sums times ``factor`` (a time average adds frames' sums scaled by weights
        that sum to 1)."""
        return CGSums(self.mesh, self.kernel, self.gravity, self.derivatives,
                      self.buffer * factor, self.time)

    def field(self):
        return CGField(self)


def _weights(snap, owned):
    n = snap.n_particles
    if owned is None:
        pw = np.ones(n)
    else:
        owned = np.asarray(owned, dtype=np.bool_)
        if owned.shape != (n,):
            raise InputError(f"owned: got shape {owned.shape}, expected ({n},)")
        pw = owned.astype(np.float64)
    cw = 0.5 * (pw[snap.contact_i] + pw[snap.contact_j])
    ww = pw[snap.wall_i]
    return pw, cw, ww


def _prepared(snap, x, period):
    """The snapshot's arrays in an order that keeps neighbours together (kept with it and
    shared by every later coarse-graining of it): particles along the Morton curve, contacts
    and wall contacts by the place of their particle i, with the contact indices renumbered.
    Each contact then reads its particles and writes the buffer rows close to the previous
    one's, whatever order the file had. Also each particle's contact count and fabric sum."""
    def make():
        from . import _kernels as SK

        order, rank = SK.morton_order(x)
        ci = rank[snap.contact_i]
        cj = rank[snap.contact_j]
        co = np.argsort(ci, kind="stable")
        wi = rank[snap.wall_i]
        wo = np.argsort(wi, kind="stable")
        xs = np.ascontiguousarray(x[order])
        cp = np.ascontiguousarray(snap.contact_point[co])
        normal = snap.normal[co] if snap.normal is not None else np.zeros((0, 3))
        ci, cj = ci[co], cj[co]
        z, fab = K.particle_contact_terms(len(xs), ci, cj, cp, normal, snap.normal is not None,
                                          xs, period)
        ones = [np.ones(n) for n in (len(xs), len(ci), len(wi))]
        return dict(all=(*ones, [np.arange(len(o), dtype=np.int64) for o in ones]),
                    order=order, co=co, wo=wo, x=xs, v=np.ascontiguousarray(snap.v[order]),
                    mass=snap.mass[order], vol=snap.volume_p[order], ci=ci, cj=cj, cp=cp,
                    cf=np.ascontiguousarray(snap.contact_force[co]), wi=wi[wo],
                    wp=np.ascontiguousarray(snap.wall_point[wo]),
                    wf=np.ascontiguousarray(snap.wall_force[wo]), z=z, fab=fab)
    return snap.memo(("cg order", tuple(period)), make)


#: a buffer this small (bytes) is summed in CHUNKS fixed chunks of the items, each into its own
#: copy; a larger one by slabs of the mesh, one a thread
SMALL_BUFFER = 1 << 20
CHUNKS = 16


def _cuts(nb, kept, nthreads):
    """The split axis (the kept axis with the most bins) and the slabs of bins along it."""
    axes = [a for a in range(3) if kept[a]] or [0]
    split = max(axes, key=lambda a: nb[a])
    n = int(max(1, min(nthreads, nb[split])))
    return split, np.linspace(0, nb[split], n + 1).round().astype(np.int64)


def cg_sums(snap, mesh, *, kernel="lucy", width=None, cutoff=None, owned=None,
            derivatives=False, kinematics="auto") -> CGSums:
    """The per-point sums of one snapshot on a :class:`CGMesh` (see :func:`coarse_grain`).

    ``owned`` (n,) bool: only these particles and their wall contacts are summed, and each
    particle–particle contact with the weight ``(owned_i + owned_j) / 2``, so the sums of MPI
    ranks that own disjoint particles (and hold every contact of them) add up to the sums of
    the whole frame.
    """
    from .compute import _check_snapshot
    from .kinematics import kinematics as _kinematics

    snap = _check_snapshot(snap)
    if not isinstance(mesh, CGMesh):
        raise ArgumentTypeError(f"mesh: got {show(mesh)}, expected a CGMesh")
    if width is None:
        width = 2.0 * float(np.mean(snap.bounding_radius))
    ker = _Kernel(kernel, width, cutoff, int(mesh.kept.sum()))
    if derivatives and ker.name == "heaviside":
        raise InputError("derivatives: the heaviside kernel has no derivative (it jumps at "
                         "its radius); use lucy or gaussian")
    period = np.asarray(snap.period, float)
    for a in range(3):
        if period[a] > 0 and mesh.kept[a]:
            if 2.0 * ker.cutoff > period[a]:
                raise InputError(
                    f"width: the kernel's cutoff {ker.cutoff:g} m is more than half the "
                    f"periodic length {period[a]:g} m along {_AXES[a]}")
            dom_lo = np.asarray(snap.meta["domain"][0], float)[a]
            if mesh.points is None and not (
                    math.isclose(mesh.lo[a], dom_lo, rel_tol=0, abs_tol=1e-12 * period[a])
                    and math.isclose(mesh.hi[a] - mesh.lo[a], period[a], rel_tol=1e-12)):
                raise InputError(
                    f"bounds: along the periodic axis {_AXES[a]} the mesh must span the "
                    f"period [{dom_lo:g}, {dom_lo + period[a]:g}] (got [{mesh.lo[a]:g}, "
                    f"{mesh.hi[a]:g}])")
    x = snap.x
    if period.any():
        x = wrap_into(x, np.asarray(snap.meta["domain"][0], float), period)
    pre = _prepared(snap, np.ascontiguousarray(x), period)
    if owned is None:       # everything, with weight 1 (kept with the ordering)
        pw, cw, ww, rows = pre["all"]
    else:
        pw, cw, ww = _weights(snap, owned)
        pw, cw, ww = pw[pre["order"]], cw[pre["co"]], ww[pre["wo"]]
        rows = [np.flatnonzero(wt).astype(np.int64) for wt in (pw, cw, ww)]
    acc = np.zeros((0, 3))
    use_acc = False
    if derivatives:
        a, _, _ = _kinematics(snap, kinematics)
        acc, use_acc = np.ascontiguousarray(a[pre["order"]]), True
    P, glo, h, nb, start, pts = mesh.bins(ker.cutoff, period)
    split, cuts = _cuts(nb, mesh.kept, numba.get_num_threads())
    sums = CGSums(mesh, ker, snap.gravity, derivatives, time=snap.meta.get("time"))
    nchunks = CHUNKS if sums.buffer.nbytes <= SMALL_BUFFER else 0
    # a profile on a mesh (one kept axis) has its own pass
    profile = (int(np.flatnonzero(mesh.kept)[0]) if nchunks and ker.nkept == 1
               and mesh.points is None and not derivatives else -1)
    K.accumulate(sums.buffer, pre["x"], pre["mass"], pre["vol"], pre["v"], acc, use_acc,
                 pre["z"], pre["fab"], pw, pre["ci"], pre["cj"], pre["cp"], pre["cf"], cw,
                 pre["wi"], pre["wp"], pre["wf"], ww, ker.kind, ker.nkept, mesh.kept,
                 ker.cutoff, ker.sd, ker.A, period, mesh.lo, mesh.hi, glo, h, nb, start, pts,
                 P, split, cuts, bool(derivatives), *rows, mesh.points is None,
                 nchunks, profile)
    return sums


def coarse_grain(snap, kernel="lucy", width=None, *, mesh=None, points=None, bounds=None,
                 dims="xyz", cutoff=None, owned=None, derivatives=False, kinematics="auto",
                 comm=None):
    """Continuum fields of one snapshot by coarse-graining.

    Parameters
    ----------
    snap : Snapshot
    kernel : "lucy" (default), "gaussian" or "heaviside"
    width : float
        Lucy and Heaviside: the kernel's radius (its cutoff). Gaussian: its standard deviation
        (cut off at ``cutoff``, default 3 widths, and shifted to reach 0 there). Default: a
        particle diameter (twice the mean bounding radius).
    mesh : int or tuple of ints
        Points along the kept axes (cell centres of ``bounds``), or 3 numbers with 1 on the
        averaged axes.
    points : (m, 3) array
        Instead of a mesh: evaluate at these points.
    bounds : (lo, hi) or Box
        The mesh's box, and the extent averaged over on the averaged axes. Default: the
        snapshot's domain when it has one, else the particles' extent.
    dims : "xyz", "xy", "xz", "yz", "x", "y", "z" or "0"
        The axes the fields vary along; the others are averaged over the bounds (``"z"``: a
        depth profile; ``"0"``: one average over the whole box).
    derivatives : bool
        Also the exact divergence of the contact stress, the flux divergence
        ``∇·(Σ m v v phi)`` and ``Σ m a phi`` (for balance checks).
    owned : (n,) bool, comm : mpi4py communicator
        Sum only owned particles (see :func:`cg_sums`) and add the ranks' sums (every rank
        gets the whole field).

    Returns
    -------
    CGField

    Examples
    --------
    >>> import numpy as np, stressgrid as sg
    >>> snap = sg.examples.random_assembly(300, seed=2)
    >>> f = sg.coarse_grain(snap, "lucy", 0.3, mesh=8, dims="z")
    >>> f.density.shape
    (1, 1, 8)
    """
    return CGField(cg_frame(snap, kernel, width, mesh=mesh, points=points, bounds=bounds,
                            dims=dims, cutoff=cutoff, owned=owned, derivatives=derivatives,
                            kinematics=kinematics, comm=comm))


def cg_frame(snap, kernel="lucy", width=None, *, mesh=None, points=None, bounds=None,
             dims="xyz", cutoff=None, owned=None, derivatives=False, kinematics="auto",
             comm=None) -> CGSums:
    """The :class:`CGSums` of :func:`coarse_grain` (same arguments)."""
    from .compute import _check_snapshot

    base = _check_snapshot(snap)
    if (mesh is None) == (points is None):
        raise ArgumentTypeError("coarse_grain: give mesh=(points per kept axis) or "
                                "points=(m, 3) array, one of them")
    lo, hi = _bounds_of(base, bounds)
    m = CGMesh(lo, hi, dims, shape=mesh, points=points)
    sums = cg_sums(base, m, kernel=kernel, width=width, cutoff=cutoff, owned=owned,
                   derivatives=derivatives, kinematics=kinematics)
    if comm is not None and comm.Get_size() > 1:
        from mpi4py import MPI

        comm.Allreduce(MPI.IN_PLACE, sums.buffer, op=MPI.SUM)
    return sums


def coarse_grain_frames(frames, kernel="lucy", width=None, *, time_kernel=None,
                        time_width=None, at=None, bounds=None, progress=False, **kwargs):
    """One field averaged over several frames (any iterable of Snapshots, e.g. a reader's
    frames, read one at a time).

    Without ``time_kernel`` every frame has the same weight (MercuryCG's time average). With
    ``time_kernel`` ("lucy", "gaussian" or "heaviside"), ``time_width`` (s) and ``at`` (s),
    frame ``k`` weighs ``phi_t(t_k - at)``, normalised to sum 1: a field smoothed in time about
    ``at``. The fields are made from the averaged sums (``V = <p> / <rho>``, and the kinetic
    stress is about that velocity). ``bounds`` default to the first frame's.
    """
    from ._progress import Progress

    tker = None
    if time_kernel is not None:
        if time_width is None or at is None:
            raise InputError("time_kernel: needs time_width (s) and at (the time, s, the "
                             "field is smoothed about)")
        tker = _Kernel(time_kernel, time_width, None, 1)
        at = float(at)
    total = None
    wsum = 0.0
    try:
        count = len(frames)
    except TypeError:
        count = 0
    with Progress(count, "frames", "cg ", enabled=progress) as bar:
        for snap in frames:
            if tker is None:
                w = 1.0
            else:
                t = snap.meta.get("time")
                if t is None:
                    raise InputError("time_kernel: a frame has no time (the data gives "
                                     "none; average without a time kernel)")
                w = K.phi(tker.kind, (float(t) - at) ** 2, tker.cutoff, tker.sd, tker.A)
            if bounds is None:
                bounds = _bounds_of(snap, None)
            if w > 0:
                part = cg_frame(snap, kernel, width, bounds=bounds, **kwargs).scaled(w)
                total = part if total is None else total + part
                wsum += w
            bar.update()
    if total is None:
        raise InputError("frames: no frame to average" if tker is None else
                         f"time_width: no frame is within {tker.cutoff:g} s of t = {at:g} s")
    return CGField(total.scaled(1.0 / wsum))


class CGField:
    """Coarse-grained fields on a :class:`CGMesh`; arrays have the mesh's shape (``(nx, ny,
    nz)`` with 1 on averaged axes, or ``(m,)`` for points), plus ``(3,)`` for vectors and
    ``(3, 3)`` for tensors (force index first). SI units."""

    def __init__(self, sums: CGSums):
        self.sums = sums
        self.mesh = sums.mesh
        self.kernel = sums.kernel.name
        self.width = sums.kernel.width
        self.cutoff = sums.kernel.cutoff
        self.dims = self.mesh.dims
        self._scale = 1.0 / self.mesh.averaged_volume()

    def _slot(self, start, n):
        arr = self.sums.buffer[:, start:start + n] * self._scale
        shp = self.mesh.shape
        if n == 1:
            return arr[:, 0].reshape(shp)
        if n == 3:
            return arr.reshape(shp + (3,))
        return arr.reshape(shp + (3, 3))

    @property
    def shape(self) -> tuple:
        return self.mesh.shape

    @property
    def coordinates(self) -> np.ndarray:
        return self.mesh.coordinates

    @property
    def density(self):
        """Mass density (kg/m^3)."""
        return self._slot(K.RHO, 1)

    @property
    def momentum(self):
        """Momentum density (kg/(m^2 s))."""
        return self._slot(K.MOM, 3)

    @property
    def velocity(self):
        """``p / rho`` (m/s); NaN where there is no mass."""
        rho = self.density
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(rho[..., None] > 0, self.momentum / rho[..., None], np.nan)

    @property
    def kinetic_stress(self):
        """``-Σ m v' ⊗ v' phi`` about the local velocity (Pa); 0 where there is no mass."""
        mvv = self._slot(K.MVV, 9)
        p = self.momentum
        rho = self.density
        with np.errstate(invalid="ignore", divide="ignore"):
            pp = np.where(rho[..., None, None] > 0,
                          p[..., :, None] * p[..., None, :] / rho[..., None, None], 0.0)
        return -(mvv - pp)

    @property
    def contact_stress(self):
        """The contact stress (Pa) of particle–particle and wall contacts, from the line
        integral along each branch path."""
        return self._slot(K.CONTACT, 9)

    @property
    def stress(self):
        """Total stress: kinetic plus contact (Pa)."""
        return self.kinetic_stress + self.contact_stress

    @property
    def traction(self):
        """The walls' interaction force density ``Σ f_w phi(r - c_w)`` (N/m^3)."""
        return self._slot(K.TRACTION, 3)

    @property
    def body_force(self):
        """``rho g`` (N/m^3)."""
        return self.density[..., None] * self.sums.gravity

    @property
    def number_density(self):
        """Particles per m^3."""
        return self._slot(K.NUM, 1)

    @property
    def solid_fraction(self):
        return self._slot(K.SOLID, 1)

    @property
    def coordination(self):
        """Mean number of particle–particle contacts per particle (NaN where none)."""
        num = self.number_density
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(num > 0, self._slot(K.COORD, 1) / num, np.nan)

    @property
    def coordination_density(self):
        """Contact sides per m^3 (``Σ z phi``)."""
        return self._slot(K.COORD, 1)

    @property
    def fabric(self):
        """Mean ``n ⊗ n`` over the contact sides (trace 1; NaN where none)."""
        den = self._slot(K.COORD, 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den[..., None, None] > 0,
                            self._slot(K.FABRIC, 9) / den[..., None, None], np.nan)

    def _needs_derivatives(self):
        if not self.sums.derivatives:
            raise InputError("this field was made without derivatives=True")

    @property
    def contact_stress_divergence(self):
        """``∇·sigma_contact`` (N/m^3), from the kernel's exact derivative."""
        self._needs_derivatives()
        return self._slot(K.DIVC, 3)

    @property
    def flux_divergence(self):
        """``∇·(Σ m v ⊗ v phi)`` (N/m^3), from the kernel's exact derivative; equals
        ``∇·(rho V V) - ∇·sigma_kinetic``."""
        self._needs_derivatives()
        return self._slot(K.FLUX, 3)

    @property
    def momentum_rate(self):
        """``∂p/∂t = Σ m a phi - ∇·(Σ m v ⊗ v phi)`` from the frame's accelerations (N/m^3)."""
        self._needs_derivatives()
        return self._slot(K.MA, 3) - self._slot(K.FLUX, 3)

    def balance_residual(self):
        """``∇·sigma + rho g + t - ∂p/∂t - ∇·(rho V V)``, which is ``∇·sigma_contact + rho g +
        t - Σ m a phi`` (N/m^3): zero when the frame's accelerations are its forces over its
        masses."""
        self._needs_derivatives()
        return (self.contact_stress_divergence + self.body_force + self.traction
                - self._slot(K.MA, 3))

    def profile(self) -> pd.DataFrame:
        """Every point as a row: its coordinates on the kept axes, then every scalar, vector
        component and tensor component (``sxx`` ... of the total stress, ``cxx`` ... of the
        contact stress, ``kxx`` ... of the kinetic stress)."""
        xyz = self.coordinates.reshape(-1, 3)
        cols = {}
        for a in range(3):
            if self.mesh.kept[a] or self.mesh.points is not None:
                cols[_AXES[a]] = xyz[:, a]
        n = len(xyz)
        cols["density"] = self.density.reshape(n)
        cols["solid_fraction"] = self.solid_fraction.reshape(n)
        cols["number_density"] = self.number_density.reshape(n)
        cols["coordination"] = self.coordination.reshape(n)
        for name, arr in (("v", self.velocity), ("t", self.traction)):
            arr = arr.reshape(n, 3)
            for a in range(3):
                cols[f"{name}{_AXES[a]}"] = arr[:, a]
        for prefix, arr in (("s", self.stress), ("c", self.contact_stress),
                            ("k", self.kinetic_stress), ("fabric_", self.fabric)):
            arr = arr.reshape(n, 3, 3)
            for a in range(3):
                for b in range(3):
                    cols[f"{prefix}{_AXES[a]}{_AXES[b]}"] = arr[:, a, b]
        return pd.DataFrame(cols)

    def integral(self, name="contact_stress"):
        """The field summed over the mesh times the mesh cell volume (a mesh that covers the
        support of every term gives ``Σ`` of the particles' or contacts' amounts)."""
        if self.mesh.points is not None:
            raise InputError("integral: needs a mesh, not points")
        arr = getattr(self, name)
        cell = float(np.prod(self.mesh.spacing[self.mesh.kept])) * self.mesh.averaged_volume()
        return arr.reshape((-1,) + arr.shape[len(self.mesh.shape):]).sum(axis=0) * cell

    def write(self, path, overwrite=False):
        """Write ``.vti`` (point data at the mesh points, for ParaView), or :meth:`profile` as
        ``.csv`` or ``.parquet``, by the suffix."""
        from .output.cg import write_cg

        return write_cg(self, path, overwrite)

    to_vtk = to_table = write

    def __repr__(self):
        return (f"CGField({self.kernel}, width={self.width:g} m, dims={self.dims!r}, "
                f"shape={self.shape})")
