"""The data model: one frame of particles, particle–particle contacts and wall contacts.

All columns follow docs/formats.md#canonical-columns (SI units). Arrays are float64 (ids int64),
stored struct-of-arrays and
made read-only once the snapshot is built.
"""

from __future__ import annotations

import functools
from types import MappingProxyType
from typing import Mapping

import numpy as np
import pandas as pd

from .errors import InputError
from .geometry import min_image, quaternion_to_matrix, show

__all__ = ["Snapshot", "PARTICLE_COLUMNS", "CONTACT_COLUMNS", "WALL_COLUMNS", "check_range",
           "VALUE_LIMIT"]

PARTICLE_COLUMNS = (
    "id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "ax", "ay", "az",
    "dwx", "dwy", "dwz", "mass", "radius", "a", "b", "c", "q0", "q1", "q2", "q3", "density",
)
CONTACT_COLUMNS = ("i", "j", "cx", "cy", "cz", "fx", "fy", "fz", "overlap", "nx", "ny", "nz")
WALL_COLUMNS = ("i", "wall", "cx", "cy", "cz", "fx", "fy", "fz")

#: a contact point farther than this many bounding radii from a particle it touches is an error
CONTACT_DISTANCE_LIMIT = 1.5


def _as_columns(table, what: str) -> dict:
    """A DataFrame or a mapping of array-likes -> dict of 1-D numpy arrays of one length."""
    if table is None:
        return {}
    if isinstance(table, pd.DataFrame):
        cols = {str(k): table[k].to_numpy() for k in table.columns}
    elif isinstance(table, Mapping):
        cols = {}
        for k, v in table.items():
            arr = np.asarray(v)
            if arr.ndim != 1:
                raise InputError(
                    f"{what}: column '{k}' has shape {arr.shape}, expected a 1-D column")
            cols[str(k)] = arr
    else:
        raise InputError(
            f"{what}: got {type(table).__name__}, expected a pandas DataFrame or a dict of arrays")
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        first = next(iter(lengths))
        for k, n in lengths.items():
            if n != lengths[first]:
                raise InputError(
                    f"{what}: column '{k}' has {n} rows but column '{first}' has "
                    f"{lengths[first]} (all columns must have the same length)")
    return cols


#: the largest magnitude of any value: beyond it the formulas' products and sums (force x
#: length, summed over millions of contacts) could overflow to inf
VALUE_LIMIT = 1e100


def check_range(arr, where, name, ids=None):
    """Raise :class:`InputError` at the first value of ``arr`` that is NaN, inf or beyond
    :data:`VALUE_LIMIT` (``where``: the file or table named in the message)."""
    bad = ~(np.abs(arr) <= VALUE_LIMIT)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        label = f" (particle id {int(ids[row])})" if ids is not None else ""
        v = float(arr[row])
        expected = ("a finite number" if not np.isfinite(v) else
                    f"|value| <= {VALUE_LIMIT:g} (larger values overflow the stress sums)")
        raise InputError(f"{where}: column '{name}' row {row}{label} is {v:g}, expected "
                         f"{expected}")


def _float_col(cols: dict, name: str, what: str, ids=None) -> np.ndarray:
    try:
        arr = np.asarray(cols[name], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: column '{name}' is not numeric") from None
    check_range(arr, what, name, ids)
    return arr


def _vec(cols: dict, names, what: str, ids=None, default=None, n=0):
    """Stack three columns into (n, 3); all or none of them must be present."""
    present = [k in cols for k in names]
    if not any(present):
        return None if default is None else np.full((n, 3), default, dtype=np.float64)
    if not all(present):
        missing = [k for k, p in zip(names, present) if not p]
        raise InputError(
            f"{what}: has '{names[present.index(True)]}' but not {missing} "
            f"(expected all of {', '.join(names)})")
    return np.column_stack([_float_col(cols, k, what, ids) for k in names])


def _int_col(cols: dict, name: str, what: str) -> np.ndarray:
    raw = np.asarray(cols[name])
    if raw.dtype.kind in "iu":
        return raw.astype(np.int64)
    try:
        as_f = raw.astype(np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: column '{name}' must hold integer particle ids") from None
    row = first_non_integer(as_f)
    if row >= 0:
        raise InputError(
            f"{what}: column '{name}' row {row} is {show(raw[row])}, expected an integer "
            f"particle id (below 2^63)")
    return as_f.astype(np.int64)


def first_non_integer(values) -> int:
    """The first row of float ``values`` that is not an integer fitting int64 (NaN, inf,
    fractional, beyond 2^63), or -1."""
    bad = ~(np.abs(values) < 2.0 ** 63) | (values != np.round(values))
    return int(np.flatnonzero(bad)[0]) if bad.any() else -1


def _freeze(*arrays):
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False


#: the attribute names of earlier releases, and their new names
RENAMED = {"ci": "contact_i", "cj": "contact_j", "cpoint": "contact_point",
           "cforce": "contact_force", "wi": "wall_i", "wpoint": "wall_point",
           "wforce": "wall_force", "a_data": "data_acceleration",
           "dw_data": "data_angular_acceleration"}


class Snapshot:
    """One frame: particles, particle–particle contacts, wall contacts and metadata
    (docs/formats.md#canonical-columns).

    Parameters
    ----------
    particles : DataFrame or dict of arrays
        Canonical particle columns: ``id x y z`` and a shape (``radius``, or ``a b c`` with
        ``q0 q1 q2 q3``), ``mass`` (or ``density``); optional ``vx vy vz``, ``wx wy wz``,
        ``ax ay az``, ``dwx dwy dwz``. Missing velocities and angular velocities are zero.
    contacts : DataFrame or dict of arrays, optional
        ``i j cx cy cz fx fy fz``: the force on particle ``i`` exerted by ``j`` at the contact
        point; optional ``overlap`` and unit normal ``nx ny nz`` (from i to j).
    wall_contacts : DataFrame or dict of arrays, optional
        ``i wall cx cy cz fx fy fz``: the force on particle ``i`` from a wall.
    gravity : 3 floats
        Gravitational acceleration vector.
    **meta
        ``time``, ``step``, ``domain`` ((lo, hi)), ``periodic`` (3 bools; needs ``domain``),
        ``units``, ``source``, ``walls`` (True when the system has walls, whether or not their
        contacts are given), and anything else.

    Attributes
    ----------
    ids, x, v, w, mass : arrays
        Per particle, in row order: id, centroid (m), velocity (m/s), angular velocity (rad/s),
        mass (kg).
    semi, rot : arrays
        Semi-axes (n, 3) (spheres: the radius three times) and body-to-global rotation matrices
        (n, 3, 3), or None for spheres.
    data_acceleration, data_angular_acceleration : arrays or None
        The accelerations the data gave (``ax ay az``, ``dwx dwy dwz``), or None.
    contact_i, contact_j : int arrays
        Per contact, the particle rows of i and j.
    contact_point, contact_force : (n_contacts, 3) arrays
        The contact point (m) and the force on i from j (N).
    overlap, normal : arrays or None
        As given.
    wall_i, wall_label, wall_point, wall_force : arrays
        Per wall contact: the particle row, the wall's label, the contact point, the force on
        the particle from the wall.

    The names of earlier releases (``ci``, ``cj``, ``cpoint``, ``cforce``, ``wi``, ``wpoint``,
    ``wforce``, ``a_data``, ``dw_data``) still work, with a DeprecationWarning, for one release.

    Examples
    --------
    >>> import stressgrid as sg
    >>> snap = sg.Snapshot(
    ...     {"id": [1, 2], "x": [0.0, 1.0], "y": [0.0, 0.0], "z": [0.0, 0.0],
    ...      "radius": [0.5, 0.5], "mass": [1.0, 1.0]},
    ...     {"i": [1], "j": [2], "cx": [0.5], "cy": [0.0], "cz": [0.0],
    ...      "fx": [-10.0], "fy": [0.0], "fz": [0.0]}, gravity=(0, 0, 0))
    >>> snap.n_particles, snap.n_contacts
    (2, 1)
    """

    def __getattr__(self, name):
        """The names of earlier releases (:data:`RENAMED`), with a DeprecationWarning."""
        new = RENAMED.get(name)
        if new is None:
            raise AttributeError(f"'Snapshot' object has no attribute {name!r}")
        import warnings

        warnings.warn(f"Snapshot.{name} is deprecated; use Snapshot.{new}", DeprecationWarning,
                      stacklevel=2)
        return getattr(self, new)

    def __init__(self, particles, contacts=None, wall_contacts=None, gravity=(0.0, 0.0, -9.81),
                 **meta):
        g = np.asarray(gravity, dtype=np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InputError(f"gravity: got {gravity!r}, expected 3 finite numbers")
        self.gravity = g
        self._read_particles(_as_columns(particles, "particles"))
        self._read_contacts(_as_columns(contacts, "contacts"))
        self._read_walls(_as_columns(wall_contacts, "wall_contacts"), wall_contacts is not None)
        self._read_meta(meta)
        self._check_contact_points()
        _freeze(self.gravity, self.ids, self.x, self.v, self.w, self.data_acceleration,
                self.data_angular_acceleration, self.mass, self.semi, self.rot, self.contact_i,
                self.contact_j, self.contact_point, self.contact_force, self.overlap, self.normal,
                self.wall_i, self.wall_label, self.wall_point, self.wall_force)
        self._cache = {}

    def with_contacts(self, contacts=None, keep_walls=False):
        """The same particles (their validated arrays shared, not copied) with other contacts:
        ``contacts`` a table as for the constructor (validated like one), the wall contacts
        kept only with ``keep_walls``. This is how a frame streamed in chunks of contacts
        (:meth:`stressgrid.io.Reader.stream`) is summed without holding all its contacts."""
        new = object.__new__(Snapshot)
        new.__dict__.update(self.__dict__)
        new._read_contacts(_as_columns(contacts, "contacts"))
        if not keep_walls:
            new._read_walls({}, False)
        new._check_contact_points()
        _freeze(new.contact_i, new.contact_j, new.contact_point, new.contact_force, new.overlap,
                new.normal)
        new._cache = {}
        return new

    # ------------------------------------------------------------------ construction
    def _read_particles(self, cols):
        what = "particles"
        for k in ("id", "x", "y", "z"):
            if k not in cols:
                raise InputError(
                    f"{what}: missing column '{k}' (expected canonical columns id, x, y, z, "
                    f"radius or a/b/c, mass or density)")
        ids = _int_col(cols, "id", what)
        n = len(ids)
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order]
        dup = np.flatnonzero(sorted_ids[1:] == sorted_ids[:-1])
        if dup.size:
            k = dup[0]
            raise InputError(
                f"{what}: duplicate id {int(sorted_ids[k])} (rows {int(order[k])} and "
                f"{int(order[k + 1])}); particle ids must be unique")
        self.ids = ids
        self._id_order = order
        self._sorted_ids = sorted_ids
        self.x = _vec(cols, ("x", "y", "z"), what, ids)
        self.v = _vec(cols, ("vx", "vy", "vz"), what, ids, default=0.0, n=n)
        self.w = _vec(cols, ("wx", "wy", "wz"), what, ids, default=0.0, n=n)
        self.data_acceleration = _vec(cols, ("ax", "ay", "az"), what, ids)
        self.data_angular_acceleration = _vec(cols, ("dwx", "dwy", "dwz"), what, ids)
        self.has_velocity = "vx" in cols
        self.has_angular_velocity = "wx" in cols
        if "a" in cols or "b" in cols or "c" in cols:
            semi = _vec(cols, ("a", "b", "c"), what, ids)
            q = None
            if "q0" in cols:
                qs = [_float_col(cols, k, what, ids) if k in cols else None
                      for k in ("q0", "q1", "q2", "q3")]
                if any(c is None for c in qs):
                    raise InputError(f"{what}: has 'q0' but not all of q0, q1, q2, q3")
                q = np.column_stack(qs)
                norm = np.linalg.norm(q, axis=1)
                bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
                if bad.size:
                    r = int(bad[0])
                    raise InputError(
                        f"{what}: quaternion of row {r} (id {int(ids[r])}) has norm {norm[r]:.6g}, "
                        f"expected a unit quaternion (q0 q1 q2 q3, scalar first)")
            self.semi = semi
            self.rot = quaternion_to_matrix(q) if q is not None else None
            self.quat = q
            self.is_sphere = False
        elif "radius" in cols:
            r = _float_col(cols, "radius", what, ids)
            self.semi = np.repeat(r[:, None], 3, axis=1)
            self.rot = None
            self.quat = None
            self.is_sphere = True
        else:
            raise InputError(
                f"{what}: no shape columns (expected 'radius' for spheres, or 'a', 'b', 'c' "
                f"semi-axes with 'q0'..'q3' for ellipsoids)")
        bad = np.flatnonzero(~(self.semi > 0).all(axis=1))
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"{what}: row {r} (id {int(ids[r])}) has a non-positive size {self.semi[r]}, "
                f"expected positive radii")
        self.volume_p = 4.0 / 3.0 * np.pi * self.semi.prod(axis=1)
        if "mass" in cols:
            self.mass = _float_col(cols, "mass", what, ids)
        elif "density" in cols:
            self.mass = _float_col(cols, "density", what, ids) * self.volume_p
        else:
            raise InputError(
                f"{what}: no 'mass' column, and no 'density' column to derive it from the shape")
        bad = np.flatnonzero(~(self.mass > 0))
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"{what}: row {r} (id {int(ids[r])}) has mass {self.mass[r]}, expected > 0")

    def rows_of(self, ids, what: str, column: str) -> np.ndarray:
        """Row indices of particle ids; unknown ids raise :class:`InputError` naming the row."""
        ids = np.asarray(ids, dtype=np.int64)
        sid = self._sorted_ids
        if len(sid) and len(ids) and sid[-1] - sid[0] == len(sid) - 1:
            # contiguous ids (the common 0..n-1 or 1..n): a row is an offset, no search
            rel = ids - sid[0]
            bad = np.flatnonzero((rel < 0) | (rel >= len(sid)))
            if bad.size:
                r = int(bad[0])
                raise InputError(
                    f"{what}: row {r} names particle id {int(ids[r])} in column '{column}', "
                    f"which is not in the particle table")
            return self._id_order[rel]
        pos = np.searchsorted(self._sorted_ids, ids)
        pos_c = np.minimum(pos, len(self._sorted_ids) - 1)
        ok = (len(self._sorted_ids) > 0) & (self._sorted_ids[pos_c] == ids) if len(ids) else \
            np.zeros(0, bool)
        if not np.all(ok):
            r = int(np.flatnonzero(~ok)[0])
            raise InputError(
                f"{what}: row {r} names particle id {int(ids[r])} in column '{column}', "
                f"which is not in the particle table")
        return self._id_order[pos_c]

    def _read_contacts(self, cols):
        what = "contacts"
        if not cols:
            self.contact_i = self.contact_j = np.zeros(0, np.int64)
            self.contact_point = self.contact_force = np.zeros((0, 3))
            self.overlap = None
            self.normal = None
            return
        for k in ("i", "j", "cx", "cy", "cz", "fx", "fy", "fz"):
            if k not in cols:
                raise InputError(
                    f"{what}: missing column '{k}' (expected i, j, cx, cy, cz, fx, fy, fz; "
                    f"a missing contact point is reconstructed by the readers from overlap "
                    f"and normal)")
        i_ids = _int_col(cols, "i", what)
        j_ids = _int_col(cols, "j", what)
        same = np.flatnonzero(i_ids == j_ids)
        if same.size:
            r = int(same[0])
            raise InputError(f"{what}: row {r} is a contact of particle {int(i_ids[r])} "
                             f"with itself (i == j)")
        self.contact_i = self.rows_of(i_ids, what, "i")
        self.contact_j = self.rows_of(j_ids, what, "j")
        self.contact_point = _vec(cols, ("cx", "cy", "cz"), what)
        self.contact_force = _vec(cols, ("fx", "fy", "fz"), what)
        self.overlap = _float_col(cols, "overlap", what) if "overlap" in cols else None
        self.normal = _vec(cols, ("nx", "ny", "nz"), what)

    def _read_walls(self, cols, given):
        what = "wall_contacts"
        self.has_wall_contacts = given
        if not cols:
            self.wall_i = np.zeros(0, np.int64)
            self.wall_label = np.zeros(0, dtype=object)
            self.wall_point = self.wall_force = np.zeros((0, 3))
            return
        for k in ("i", "cx", "cy", "cz", "fx", "fy", "fz"):
            if k not in cols:
                raise InputError(
                    f"{what}: missing column '{k}' (expected i, wall, cx, cy, cz, fx, fy, fz)")
        self.wall_i = self.rows_of(_int_col(cols, "i", what), what, "i")
        n = len(self.wall_i)
        self.wall_label = np.asarray(cols["wall"]) if "wall" in cols else np.zeros(n, np.int64)
        self.wall_point = _vec(cols, ("cx", "cy", "cz"), what)
        self.wall_force = _vec(cols, ("fx", "fy", "fz"), what)

    def _read_meta(self, meta):
        meta = dict(meta)
        periodic = meta.get("periodic")
        domain = meta.get("domain")
        if domain is not None:
            lo, hi = (np.asarray(d, dtype=np.float64) for d in domain)
            if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
                raise InputError(f"meta 'domain': got {domain!r}, expected (lo, hi) with "
                                 f"3 numbers each and hi > lo")
            meta["domain"] = (lo, hi)
        if periodic is not None:
            p = np.asarray(periodic, dtype=bool)
            if p.shape != (3,):
                raise InputError(f"meta 'periodic': got {periodic!r}, expected 3 booleans")
            if p.any() and domain is None:
                raise InputError("meta 'periodic': periodic axes need 'domain' = (lo, hi) "
                                 "to know the box lengths")
            meta["periodic"] = tuple(bool(b) for b in p)
        else:
            meta["periodic"] = (False, False, False)
        self.meta = MappingProxyType(meta)
        lengths = np.zeros(3)
        if any(meta["periodic"]):
            lo, hi = meta["domain"]
            lengths = np.where(meta["periodic"], hi - lo, 0.0)
        self.period = lengths  # 0 on non-periodic axes

    def min_image(self, d: np.ndarray) -> np.ndarray:
        """Apply the minimum-image convention on periodic axes to difference vectors (n, 3)."""
        return min_image(d, self.period)

    def _check_contact_points(self):
        from ._kernels import farthest_contact_point

        rb = np.ascontiguousarray(self.bounding_radius)
        limit = CONTACT_DISTANCE_LIMIT
        x = np.ascontiguousarray(self.x)
        for rows, side in ((self.contact_i, "i"), (self.contact_j, "j")):
            if not len(rows):
                continue
            r, far = farthest_contact_point(rows, np.ascontiguousarray(self.contact_point), x, rb,
                                            self.period, limit)
            if r >= 0:
                pid = self.ids[rows[r]]
                raise InputError(
                    f"contacts: row {r} (i={int(self.ids[self.contact_i[r]])}, "
                    f"j={int(self.ids[self.contact_j[r]])}): the contact point is {far:.3g} "
                    f"radii from particle {int(pid)} (at most {limit} expected; are cx, cy, cz "
                    f"the contact point in global coordinates?)")
        if len(self.wall_i):
            r, far = farthest_contact_point(self.wall_i, np.ascontiguousarray(self.wall_point), x,
                                            rb, self.period, limit)
            if r >= 0:
                raise InputError(
                    f"wall_contacts: row {r} (i={int(self.ids[self.wall_i[r]])}): the contact "
                    f"point is {far:.3g} radii from the particle (at most {limit} expected; "
                    f"are cx, cy, cz the contact point in global coordinates?)")

    # ------------------------------------------------------------------ properties
    @property
    def n_particles(self) -> int:
        return len(self.ids)

    @property
    def n_contacts(self) -> int:
        return len(self.contact_i)

    @property
    def n_wall_contacts(self) -> int:
        return len(self.wall_i)

    @functools.cached_property
    def bounding_radius(self) -> np.ndarray:
        """Radius of each particle's bounding sphere (its largest semi-axis), (n,); made once
        and shared by :meth:`with_contacts` copies (the chunks of a stream)."""
        out = np.ascontiguousarray(self.semi.max(axis=1))
        out.flags.writeable = False
        return out

    @property
    def half_extent(self) -> np.ndarray:
        """Half-widths (n, 3) of each particle's axis-aligned bounding box."""
        if self.rot is None:
            return self.semi.copy()
        return np.sqrt(np.einsum("nkj,nj->nk", self.rot ** 2, self.semi ** 2))

    def memo(self, key, make):
        """The value kept under ``key`` for this snapshot, made by ``make()`` on first use.

        A snapshot does not change, so anything derived from it (contact force sums,
        kinematics, prepared contact blocks) is made once and shared by every later
        computation on it. ``with_contacts`` and the like start a new snapshot with no kept
        values."""
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = make()
            return value

    def extent(self):
        """(lo, hi) of the particles' extent: centroid ± bounding-box half-width."""
        if self.n_particles == 0:
            raise InputError("particles: the snapshot has no particles, so it has no extent")
        if "extent" not in self._cache:
            from ._kernels import extent

            half = self.semi if self.rot is None else self.half_extent
            self._cache["extent"] = extent(self.x, np.ascontiguousarray(half))
        lo, hi = self._cache["extent"]
        return lo.copy(), hi.copy()

    @property
    def chi(self) -> np.ndarray:
        """Second moment of mass about the centroid, global frame, (n, 3, 3) (docs/formulas.md)."""
        if "chi" not in self._cache:
            diag = self.mass[:, None] * self.semi ** 2 / 5.0
            if self.rot is None:
                chi = np.zeros((self.n_particles, 3, 3))
                idx = np.arange(3)
                chi[:, idx, idx] = diag
            else:
                chi = np.einsum("nik,nk,njk->nij", self.rot, diag, self.rot)
            chi.flags.writeable = False
            self._cache["chi"] = chi
        return self._cache["chi"]

    @property
    def inertia(self) -> np.ndarray:
        """Moment-of-inertia tensors ``I = tr(chi) 1 - chi``, (n, 3, 3)."""
        chi = self.chi
        tr = np.trace(chi, axis1=1, axis2=2)
        return tr[:, None, None] * np.eye(3) - chi

    # ------------------------------------------------------------------ tables for users
    @property
    def particles(self) -> pd.DataFrame:
        d = {"id": self.ids}
        for k, name in enumerate("xyz"):
            d[name] = self.x[:, k]
        for k, name in enumerate("xyz"):
            d["v" + name] = self.v[:, k]
        for k, name in enumerate("xyz"):
            d["w" + name] = self.w[:, k]
        if self.data_acceleration is not None:
            for k, name in enumerate("xyz"):
                d["a" + name] = self.data_acceleration[:, k]
        if self.data_angular_acceleration is not None:
            for k, name in enumerate("xyz"):
                d["dw" + name] = self.data_angular_acceleration[:, k]
        d["mass"] = self.mass
        if self.is_sphere:
            d["radius"] = self.semi[:, 0]
        else:
            for k, name in enumerate("abc"):
                d[name] = self.semi[:, k]
            if self.quat is not None:
                for k in range(4):
                    d[f"q{k}"] = self.quat[:, k]
        return pd.DataFrame(d)

    @property
    def contacts(self) -> pd.DataFrame:
        d = {"i": self.ids[self.contact_i], "j": self.ids[self.contact_j]}
        for k, name in enumerate("xyz"):
            d["c" + name] = self.contact_point[:, k]
        for k, name in enumerate("xyz"):
            d["f" + name] = self.contact_force[:, k]
        if self.overlap is not None:
            d["overlap"] = self.overlap
        if self.normal is not None:
            for k, name in enumerate("xyz"):
                d["n" + name] = self.normal[:, k]
        return pd.DataFrame(d)

    @property
    def wall_contacts(self) -> pd.DataFrame:
        d = {"i": self.ids[self.wall_i], "wall": self.wall_label}
        for k, name in enumerate("xyz"):
            d["c" + name] = self.wall_point[:, k]
        for k, name in enumerate("xyz"):
            d["f" + name] = self.wall_force[:, k]
        return pd.DataFrame(d)

    def __repr__(self):
        shape = "spheres" if self.is_sphere else "ellipsoids"
        return (f"<Snapshot {self.n_particles} {shape}, {self.n_contacts} contacts, "
                f"{self.n_wall_contacts} wall contacts>")
