"""Checkpoint files (``checkpoint.h5``): what :meth:`Simulation.save_checkpoint` writes and
``refdem run --restart`` reads.

Reading checks the whole file before anything uses it: a file that is missing, not HDF5,
truncated, not a refdem checkpoint, or lacks a dataset or attribute, is one
:class:`~refdem.config.ConfigError` naming the file and what is missing. :func:`check_case` then
compares the checkpoint with the case it is continued with (count, shape, radii or semi-axes,
material). Needs numpy and h5py only, so a bad restart is refused before the engine loads.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import config as cfg
from . import parallel as par
from .config import ConfigError
from .errors import on_all_ranks
from .observe import output_rows
from .state import CHECKPOINT

FORMAT = "refdem-checkpoint"
SCHEMA_VERSION = 2
# dataset -> shape after the particle count n (None: the first axis is not n)
DATASETS = {"ids": (), "radius": (), "x": (3,), "v": (3,), "w": (3,), "whist": (6, 6),
            "F": (3,), "T": (3,), "slots": None, "energy": None}
ELLIPSOID_DATASETS = {"semi": (3,), "q": (4,), "L": (3,)}
# the walls' positions and speeds (moving walls; absent from files of earlier versions)
WALL_DATASETS = {"wall_p": (6, 3), "wall_speed": (6,), "wall_integral": (6,)}
# a periodic cell's lo, lengths, strain rates and servo integrals, one row each (periodic runs)
CELL_DATASETS = {"cell": (4, 3)}
FIXED_SHAPES = {**WALL_DATASETS, **CELL_DATASETS}


@dataclass
class Checkpoint:
    path: Path
    step: int
    time: float
    arrays: dict                  # dataset name -> array
    material: dict | None         # the [material] it was written with (None: older file)
    case_count: int | None        # the case's [particles] count (None: older file)

    @property
    def n(self):
        return len(self.arrays["ids"])

    @property
    def ellipsoid(self):
        return "semi" in self.arrays

    def state(self):
        """The ``state=`` of a :class:`~refdem.Simulation` continuing from here."""
        state = {k: v for k, v in self.arrays.items()
                 if k not in ("ids", "energy", *WALL_DATASETS)}
        state["gid"] = self.arrays["ids"]
        state["check"] = False
        return state

    def digest(self) -> bytes:
        """A digest of everything read (ranks compare theirs: the same file on every node)."""
        h = hashlib.sha256(f"{self.step} {self.time!r} {self.material!r}".encode())
        for name in sorted(self.arrays):
            h.update(name.encode())
            h.update(np.ascontiguousarray(self.arrays[name]).tobytes())
        return h.digest()


def _fail(path, what):
    raise ConfigError(f"{path}: {what}")


def _reason(exc):
    """The useful part of an h5py / HDF5 message (the text in its last parentheses)."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if text.endswith(")") and "(" in text:
        text = text[text.rindex("(") + 1:-1]
    return text


def _text(value):
    return value.decode() if isinstance(value, bytes) else value


def read(path) -> Checkpoint:
    """Read and check a checkpoint (see the module docstring)."""
    p = Path(path)
    expected = "expected a checkpoint.h5 written by refdem run"
    if not p.exists():
        _fail(p, f"no such file, {expected}")
    if p.is_dir():
        _fail(p, f"is a directory, {expected}")
    import h5py

    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        _fail(p, f"not a readable HDF5 file ({_reason(exc)}), {expected}")
    try:
        with f:
            return _read(p, f, h5py)
    except ConfigError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:
        _fail(p, f"damaged checkpoint ({_reason(exc)}), {expected}")


def _read(p, f, h5py):
    fmt = _text(f.attrs.get("format"))
    if fmt != FORMAT:
        _fail(p, f"not a refdem checkpoint (format attribute {fmt!r}), expected format "
                 f"{FORMAT!r} (a checkpoint.h5 of refdem run)")
    schema = f.attrs.get("schema_version")
    if schema is None or int(schema) != SCHEMA_VERSION:
        _fail(p, f"checkpoint schema {schema} is not the one this refdem reads, expected "
                 f"schema_version {SCHEMA_VERSION}")
    for name in ("step", "time"):
        if name not in f.attrs:
            _fail(p, f"incomplete checkpoint: attribute '{name}' is missing, expected the "
                     f"step and time of the state")
    step, t = f.attrs["step"], f.attrs["time"]
    if not (np.ndim(step) == 0 and float(step).is_integer() and step >= 0):
        _fail(p, f"attribute 'step' = {step!r}, expected an integer >= 0")
    if not (np.ndim(t) == 0 and math.isfinite(float(t)) and t >= 0):
        _fail(p, f"attribute 'time' = {t!r}, expected a finite time >= 0 (s)")
    names = dict(DATASETS)
    present = [k for k in ELLIPSOID_DATASETS if k in f]
    if present:                        # ellipsoids: all three or none
        names.update(ELLIPSOID_DATASETS)
    if any(k in f for k in WALL_DATASETS):
        names.update(WALL_DATASETS)
    if "cell" in f:
        names.update(CELL_DATASETS)
    arrays = {}
    for name in names:
        if name not in f:
            _fail(p, f"incomplete checkpoint: dataset '{name}' is missing, expected "
                     f"{', '.join(names)}")
        obj = f[name]
        if not isinstance(obj, h5py.Dataset):
            _fail(p, f"'{name}' is a group, expected a dataset")
        try:
            data = obj[()]
        except (OSError, RuntimeError, ValueError, TypeError) as exc:
            _fail(p, f"damaged checkpoint: dataset '{name}' cannot be read ({_reason(exc)})")
        if not isinstance(data, np.ndarray) or data.dtype.kind not in "iuf":
            _fail(p, f"dataset '{name}' is not numeric, expected numbers")
        arrays[name] = data
    n = len(arrays["ids"]) if arrays["ids"].ndim == 1 else -1
    if n <= 0:
        _fail(p, f"dataset 'ids' has shape {arrays['ids'].shape}, expected (n,) with n >= 1 "
                 f"particles")
    for name, tail in names.items():
        want = (n, *tail) if tail is not None else None
        if name == "slots":
            want = (arrays["slots"].shape[0], 8) if arrays["slots"].ndim == 2 else (0, 8)
            if arrays["slots"].ndim == 2 and arrays["slots"].shape[1] == 5:
                # an earlier version's: tangential springs only (no rolling ones)
                arrays["slots"] = np.pad(arrays["slots"], ((0, 0), (0, 3)))
        elif name == "whist" and arrays["whist"].shape[1:] == (6, 3):
            arrays["whist"] = np.pad(arrays["whist"], ((0, 0), (0, 0), (0, 3)))
        elif name == "energy":
            want = (3,)
        elif name in FIXED_SHAPES:
            want = FIXED_SHAPES[name]
        if arrays[name].shape != want:
            _fail(p, f"dataset '{name}' has shape {arrays[name].shape}, expected {want}")
        if not np.all(np.isfinite(arrays[name])):
            _fail(p, f"dataset '{name}' holds non-finite values, expected finite numbers")
    ids = arrays["ids"]
    if arrays["ids"].dtype.kind == "f" and not np.all(ids == np.round(ids)):
        _fail(p, "dataset 'ids' holds non-integers, expected particle ids 1, 2, ...")
    ids = arrays["ids"] = ids.astype(np.int64)
    if ids.min() < 1 or len(np.unique(ids)) != n:
        _fail(p, "dataset 'ids' holds repeated or non-positive ids, expected distinct ids >= 1")
    if not np.all(arrays["radius"] > 0) or (present and not np.all(arrays["semi"] > 0)):
        _fail(p, "non-positive radii or semi-axes, expected sizes > 0 (m)")
    material = f.attrs.get("material")
    try:
        material = json.loads(_text(material)) if material is not None else None
    except ValueError:
        _fail(p, "attribute 'material' is not JSON, expected the [material] of the run")
    count = f.attrs.get("case_count")
    return Checkpoint(p, int(step), float(t), arrays, material,
                      int(count) if count is not None else None)


def read_on_all_ranks(path, case, overrides=False, comm=None) -> Checkpoint:
    """:func:`read` and :func:`check_case` on every rank of ``comm`` (collective): a rank that
    cannot read the file, or reads another file than rank 0, stops every rank with one
    message."""
    comm = comm if comm is not None else par.world()
    with par.collective(comm):
        ck = read(path)
        check_case(ck, case, overrides)
    other = par.ranks_differing(comm, ck.digest())
    if other:
        raise on_all_ranks(ConfigError(
            f"{path}: rank {other[0]} read another checkpoint than rank 0, expected the same "
            f"file on every rank (a path relative to another directory?)"))
    return ck


def check_case(ck: Checkpoint, case, overrides=False):
    """Refuse to continue ``ck`` with a case it does not belong to: a different particle count or
    shape always; different radii (semi-axes) or material unless ``overrides`` (then the
    checkpoint's particles run on with the case's material and run settings)."""
    p, src = ck.path, case.source
    hint = "use --restart-overrides to run on with the case's settings"
    shape = "ellipsoid" if ck.ellipsoid else "sphere"
    if shape != case.particles.shape:
        _fail(p, f"holds {shape}s, but {src} has [particles] shape = "
                 f"{case.particles.shape!r}, expected the checkpoint's shape")
    count = ck.case_count if ck.case_count is not None else ck.n
    ids = ck.arrays["ids"]
    bed = case.particles.source is not None          # the particles of a file, its ids
    if count != case.particles.count or (not bed and ids.max() > case.particles.count):
        trimmed = f" (of {count} before [trim])" if count != ck.n else ""
        _fail(p, f"holds {ck.n} particles{trimmed}, but {src} has [particles] count = "
                 f"{case.particles.count}, expected the same count")
    if overrides:
        return
    if ck.material is not None:
        mine = asdict(case.material)
        diff = [k for k in mine if k in ck.material and ck.material[k] != mine[k]]
        if diff:
            what = ", ".join(f"{k} = {ck.material[k]!r} (case: {mine[k]!r})" for k in diff)
            _fail(p, f"was written with another [material] than {src}: {what}; expected the "
                     f"same material ({hint})")
    from . import placement

    if bed:
        start = placement.bed_state(case)
        order = np.argsort(start["gid"])
        rows = order[np.searchsorted(start["gid"], ids, sorter=order).clip(0, len(order) - 1)]
        if not np.array_equal(start["gid"][rows], ids):
            _fail(p, f"holds particle ids that {case.particles.source} does not, expected the "
                     f"bed's particles ({hint})")
        sizes = start["semi"] if ck.ellipsoid else start["radius"]
        want = sizes[rows]
    else:
        radius = placement.radii(case, np.random.default_rng(case.particles.seed))[ids - 1]
        want = radius[:, None] * np.array([1.0, *case.particles.aspect]) if ck.ellipsoid \
            else radius
    got, what = (ck.arrays["semi"], "semi-axes") if ck.ellipsoid else \
        (ck.arrays["radius"], "radius")
    bad = ~np.isclose(got, want, rtol=1e-12, atol=0.0)
    if bad.ndim > 1:
        bad = bad.any(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        _fail(p, f"particle {ids[k]} has {what} {np.round(got[k], 9).tolist()} m, but {src}'s "
                 f"[particles] give {np.round(want[k], 9).tolist()} m ({int(bad.sum())} of {ck.n} "
                 f"particles differ); expected the case's particles ({hint})")


def write(path, step, time, case, ranks, rows, slots, energy, ellipsoid, walls=None,
          overwrite=False, cell=None):
    """Write a checkpoint (rank 0; ``rows`` in id order as ``save_checkpoint`` gathers them, in
    :data:`refdem.state.CHECKPOINT`'s columns)
    through an atomic output: a failed or interrupted write leaves no file under ``path``."""
    import h5py
    from stressgrid.output import atomic_output

    from .state import CHECKPOINT

    with atomic_output(path, overwrite) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["step"] = step
        f.attrs["time"] = time
        f.attrs["case"] = str(case.source)
        f.attrs["ranks"] = ranks
        f.attrs["case_count"] = case.particles.count
        f.attrs["material"] = json.dumps(asdict(case.material))
        c = CHECKPOINT
        f["ids"] = rows[:, c["gid"]][:, 0].astype(np.int64)
        f["radius"] = rows[:, c["radius"]][:, 0]
        for name in ("x", "v", "w", "F", "T"):
            f[name] = rows[:, c[name]]
        f["whist"] = rows[:, c["whist"]].reshape(-1, 6, 6)
        f["slots"] = slots
        f["energy"] = energy
        if ellipsoid:
            for name in ("semi", "q", "L"):
                f[name] = rows[:, c[name]]
        if walls is not None:
            f["wall_p"], f["wall_speed"], f["wall_integral"] = walls
        if cell is not None:
            f["cell"] = cell
    return Path(path)


def save(sim, path, overwrite=False):
    """Write everything the next step depends on (positions, velocities, this step's forces,
    every contact's spring, wall springs, energy counters) to HDF5 (collective; rank 0
    writes, through a temporary file published when complete), so that a run restarted
    with any number of ranks continues exactly as the uninterrupted one would. The case's
    [material] and particle count are recorded for ``--restart``'s checks."""
    p = Path(path)
    st = sim.state
    sim.pairs.springs_to_slots(st)
    n = st.nown
    rows = st.owned_rows(CHECKPOINT)
    slots = st.slot_rows()
    owner = np.repeat(st.gid[:n], st.hist_n[:n]).astype(float)
    slots = np.concatenate([owner[:, None], slots], axis=1)
    rows = sim.dom.gather_rows(rows)
    slots = sim.dom.gather_rows(slots)
    energy = sim.sum_over_ranks(sim.energy)
    with par.collective(sim.comm):         # rank 0 writes; every rank learns how it went
        if sim.rank == 0:
            rows = rows[np.argsort(rows[:, 0], kind="stable")]
            slots = slots[np.lexsort((slots[:, 1], slots[:, 0]))]
            wa = sim.walls.arrays
            walls = (wa.p, wa.speed, wa.integral) if sim.walls.moving else None
            ca = sim.cell.arrays
            cell = np.stack([ca.lo, ca.length, ca.rate, ca.integral]) if sim.cell.periodic \
                else None
            write(p, sim.step, sim.time, sim.case, sim.size, rows, slots, energy,
                  st.ellipsoid, walls, overwrite=overwrite, cell=cell)
    return p


def resume(cls, path, case, overrides=False, **kwargs):
    """A simulation of ``case`` (a Case, a dict or a TOML path) continued from a checkpoint
    (a path, or a :class:`refdem.checkpoint.Checkpoint` already read), written with any
    number of ranks. The checkpoint is checked completely first, and against the case: its
    particle count and shape must be the case's; its radii (semi-axes) and material too,
    unless ``overrides`` (then the checkpoint's particles run on with the case's
    [material] and [run] settings). Raises ConfigError naming the file and what is wrong
    (on every rank alike)."""
    case = case if isinstance(case, cfg.Case) else (
        cfg.from_dict(case) if isinstance(case, dict) else cfg.load(case))
    comm = kwargs.get("comm") or par.world()
    ck = path if isinstance(path, Checkpoint) else \
        read_on_all_ranks(path, case, overrides, comm)
    sim = cls(case, state=ck.state(), **kwargs)
    if sim.rank == 0:
        sim.energy[:] = ck.arrays["energy"]
    sim.step, sim.time = ck.step, ck.time
    if "wall_p" in ck.arrays and sim.walls.moving:   # where the moving walls had got to
        sim.walls.p[:] = ck.arrays["wall_p"]
        sim.walls.arrays.speed[:] = ck.arrays["wall_speed"]
        sim.walls.arrays.integral[:] = ck.arrays["wall_integral"]
        sim.rebuild()                                 # the wall masks, for the walls' places
    sim.last_rows = output_rows(sim)
    return sim
