"""Case files (TOML) -> a checked, frozen description of a run. Every key is documented in
docs/refdem.md; unknown keys and out-of-range values are errors that name the key."""

from __future__ import annotations

import math
import tomllib
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path


class ConfigError(ValueError):
    """A case file is not valid; the message names the file and the key."""


WALL_NAMES = ("x-", "x+", "y-", "y+", "z-", "z+")


@dataclass(frozen=True)
class MaterialConfig:
    youngs_modulus: float
    poisson_ratio: float
    density: float
    friction: float = 0.5
    wall_friction: float | None = None
    damping_ratio: float = 0.0
    tangential_damping_ratio: float | None = None
    limit_force: bool = False
    fixed_hertz_radius: float | None = None   # test option: R* of every ellipsoid contact
    rolling_damping: float = 0.0              # ellipsoids: damping ratio of relative rotation
    local_damping: float = 0.0                # Cundall's local damping coefficient alpha
    rolling_resistance: float = 0.0           # coefficient of rolling resistance mu_r
    rolling_resistance_damping: float = 0.3   # its damping ratio eta_r


@dataclass(frozen=True)
class ParticlesConfig:
    count: int
    radius: object              # float, (min, max) or ((size, fraction), ...)
    region_lo: tuple
    region_hi: tuple
    seed: int = 0
    placement: str = "lattice"
    lift: float = 0.0
    initial_speed: float = 0.0  # m/s, each particle in a random direction (from the seed)
    shape: str = "sphere"       # or "ellipsoid": radius is then the largest semi-axis a
    aspect: tuple = (1.0, 1.0)  # (b/a, c/a) of ellipsoids
    source: str | None = None   # `from`: a bed file stressgrid reads (then count, radius and
    frame: int = -1             # shape are the file's), its frame, format and reader options
    format: str | None = None
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ContainerConfig:
    lo: tuple
    hi: tuple
    walls: tuple = ("x-", "x+", "y-", "y+", "z-")
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None
    cylinder: float | None = None   # radius of a vertical cylinder wall about the box's axis
    periodic: tuple = (False, False, False)   # the box is a periodic cell along these axes


@dataclass(frozen=True)
class RunConfig:
    dt: float
    gravity: tuple = (0.0, 0.0, -9.81)
    steps: int | None = None
    until_rest: bool = False
    rest_speed: float = 1e-4
    rest_force: float = 1e-3
    max_time: float | None = None
    check_every: int = 1000

    def max_time_steps(self):
        """The steps that reach ``max_time`` (None without one): rounded up, without the
        round-off of ``max_time / dt`` adding a step (0.05 / 5e-7 is 100,000, not 100,001)."""
        if self.max_time is None:
            return None
        return int(math.ceil(self.max_time / self.dt - 1e-9))


@dataclass(frozen=True)
class OutputConfig:
    dir: str = "out"
    every: int = 0              # 0: only the final state
    frames: bool = True
    checkpoint_every: int = 0   # 0: a checkpoint at the end only
    blocks: bool = False        # write the block boundaries (VTK) at every output step


@dataclass(frozen=True)
class ParallelConfig:
    blocks: tuple | None = None  # (px, py, pz); None: automatic from the number of ranks
    adaptive: bool = True        # blocks follow the particles
    # how adaptive cuts are placed at each rebuild: "extent" (evenly over the particles'
    # bounding box) or "count" (equal work between them: particles and their contacts)
    balance: str = "extent"
    rebalance_every: int = 0     # steps between forced work-balancing rebuilds (0: never)


@dataclass(frozen=True)
class GridConfig:
    shape: tuple = (1, 1, 1)
    bounds: str = "particles"   # or "container"
    formula: str = "bagi"
    kernel: str | None = None   # coarse-graining as well: "lucy", "gaussian" or "heaviside"
    width: float | None = None  # its width (m); default a particle diameter
    dims: str = "xyz"           # the axes the coarse-grained fields vary along


@dataclass(frozen=True)
class TrimConfig:
    height: float
    settle: bool = True


@dataclass(frozen=True)
class WallMotion:
    """``[walls."z+"]``: how one wall of the container moves, along its inward normal. ``mode``
    "velocity": ``table`` gives its speed (m/s, positive into the sample); "stress": ``table``
    gives the normal stress (Pa, compression positive) a servo holds, moving the wall at most
    ``max_speed``, correcting ``gain`` of the stress error per step. A table is ((t, value),
    ...), linear between its points and held beyond them."""
    name: str
    mode: str
    table: tuple
    gain: float = 0.25
    max_speed: float = 0.01


@dataclass(frozen=True)
class CellMotion:
    """``[cell.x]``: how a periodic axis of the cell deforms, about its centre. ``mode`` "rate":
    ``table`` gives its true strain rate (1/s, positive: extension); "stress": ``table`` gives
    the normal stress (Pa, compression positive) a servo holds, at a strain rate of at most
    ``max_rate``, correcting ``gain`` of the stress error per step. Tables as in
    :class:`WallMotion`."""
    axis: str
    mode: str
    table: tuple
    gain: float = 0.25
    max_rate: float = 1.0


@dataclass(frozen=True)
class Case:
    material: MaterialConfig
    particles: ParticlesConfig
    container: ContainerConfig
    run: RunConfig
    output: OutputConfig = field(default_factory=OutputConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    trim: TrimConfig | None = None
    parallel: ParallelConfig = field(default_factory=ParallelConfig)
    source: str = "<dict>"
    walls: tuple = ()           # WallMotion of the walls that move
    cell: tuple = ()            # CellMotion of the periodic axes that deform


def _err(src, key, msg):
    raise ConfigError(f"{src}: [{key}] {msg}")


class _Section:
    """One table of a case file, its keys taken one by one (what is left over is unknown). A key's
    default is the one its ``config`` dataclass field declares (written there only); a field
    without one is a required key."""

    def __init__(self, src, name, data, config=None):
        self.src, self.name = src, name
        if not isinstance(data, dict):
            _err(src, name, "must be a table")
        self.data = dict(data)
        self.defaults = {} if config is None else {
            f.name: f.default for f in dataclasses.fields(config)
            if f.default is not dataclasses.MISSING}

    def take(self, key, kind, default=..., check=None, what="", finite=True):
        full = f"{self.name}.{key}" if self.name else key
        if default is ...:
            default = self.defaults.get(key, ...)
        if key not in self.data:
            if default is ...:
                _err(self.src, full, "is missing")
            return default
        value = self.data.pop(key)
        expected = what or _kind_name(kind)
        if kind in (float, int, "vec3") and isinstance(value, float) and math.isnan(value):
            _err(self.src, full, f"= nan is not a number, expected {expected}")
        if kind is float:
            if not _is_number(value):
                _err(self.src, full, f"= {value!r} is {_type_name(value)}, expected a number"
                                     + (f" {what}" if what else ""))
            value = float(value)
            if finite and not math.isfinite(value):
                _err(self.src, full, f"= {value!r} is not finite, expected {expected}")
        elif kind is int:
            if not _is_number(value) or (isinstance(value, float) and not value.is_integer()):
                _err(self.src, full, f"= {value!r} is {_type_name(value)}, expected "
                                     f"{what or 'an integer'}")
            value = int(value)
        elif kind is bool:
            if not isinstance(value, bool):
                _err(self.src, full, f"= {value!r} is {_type_name(value)}, expected true or false")
        elif kind is str:
            if not isinstance(value, str):
                _err(self.src, full, f"= {value!r} is {_type_name(value)}, expected a string"
                                     + (f" ({what})" if what else ""))
        elif kind == "vec3":
            if not (isinstance(value, list) and len(value) == 3 and all(map(_is_number, value))):
                _err(self.src, full, f"= {value!r} is not 3 numbers, expected [x, y, z]")
            value = tuple(float(v) for v in value)
            if not all(map(math.isfinite, value)):
                _err(self.src, full, f"= {list(value)!r} is not finite, expected 3 finite numbers")
        if check is not None and not check(value):
            _err(self.src, full, f"= {value!r} is out of range: expected {what}")
        return value

    def done(self):
        if self.data:
            key = sorted(self.data)[0]
            _err(self.src, f"{self.name}.{key}" if self.name else key,
                 "is not a known key (see docs/refdem.md)")


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_name(value):
    """What a TOML value is, for messages ("a string", "a table")."""
    if isinstance(value, bool):
        return "a boolean"
    for kind, name in ((str, "a string"), (dict, "a table"), (list, "a list"),
                       (int, "an integer"), (float, "a number")):
        if isinstance(value, kind):
            return name
    return f"a {type(value).__name__}"      # a date or time


def _kind_name(kind):
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string",
            "vec3": "3 numbers"}.get(kind, str(kind))


def _radius(src, value):
    key = "particles.radius"
    if _is_number(value):
        if not 0 < value < math.inf:
            _err(src, key, f"= {value!r} is out of range: expected a finite radius > 0 (m)")
        return float(value)
    if isinstance(value, list) and len(value) == 2 and all(map(_is_number, value)):
        lo, hi = float(value[0]), float(value[1])
        if not 0 < lo <= hi < math.inf:
            _err(src, key, f"= {value!r} is out of range: expected [min, max] with "
                           f"0 < min <= max (m)")
        return (lo, hi)
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        table = []
        for row in value:
            if set(row) != {"size", "fraction"}:
                _err(src, key, f"sieve rows need 'size' and 'fraction', got {sorted(row)}")
            size, frac = row["size"], row["fraction"]
            if not (_is_number(size) and _is_number(frac) and 0 < size < math.inf
                    and 0 < frac < math.inf):
                _err(src, key, f"sieve row {row!r}: expected a positive size (m) and a positive "
                               f"fraction")
            table.append((float(size), float(frac)))
        total = sum(f for _, f in table)
        if abs(total - 1.0) > 1e-6:
            _err(src, key, f"sieve fractions add up to {total:g}, expected 1")
        return tuple(table)
    _err(src, key, f"= {value!r}: expected a radius, [min, max], or a sieve table "
                   f"[{{size = R, fraction = F}}, ...]")


def _aspect(src, value):
    if not (isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))):
        _err(src, "particles.aspect", f"= {value!r}: expected [b/a, c/a]")
    ba, ca = float(value[0]), float(value[1])
    if not 0 < ca <= ba <= 1:
        _err(src, "particles.aspect", f"= {value!r}: expected 0 < c/a <= b/a <= 1")
    return (ba, ca)


def _table(top, name):
    """A required [section] of the case."""
    if name not in top.data:
        _err(top.src, name, "is missing")
    return top.data.pop(name)


def _formula(src, name):
    """A [grid] formula: one of stressgrid.FORMULAS (stressgrid's spellings), checked at load time
    so that ``refdem check`` refuses it, not the first output step of a run."""
    if name == "bagi":
        return name          # the default: no need to load stressgrid to know it
    from stressgrid.formulas import FORMULAS, resolve_formulas

    try:
        (formula,) = resolve_formulas(name)
    except ValueError:
        formula = None
    if name.strip().lower() == "all" or formula is None:
        _err(src, "grid.formula", f"= {name!r} is not a stressgrid formula, expected one of "
                                  f"{', '.join(FORMULAS)}")
    return formula


def _particles_from(src, p) -> ParticlesConfig:
    """[particles] from = "bed file": the particles of a frame of any file stressgrid reads
    (their count, sizes and shape are the file's; ``count``, if given, must agree)."""
    path = p.take("from", str, check=lambda v: v.strip() != "", what="a file name")
    for key in ("radius", "region", "placement", "lift", "aspect", "initial_speed", "seed"):
        if key in p.data:
            _err(src, f"particles.{key}", "does not apply with particles.from (the file's "
                                          "particles are used as they are)")
    if not Path(path).is_absolute() and src != "<dict>":
        path = str(Path(src).parent / path)
    frame = p.take("frame", int)
    fmt = p.take("format", str)
    options = p.data.pop("options", {})
    if not isinstance(options, dict):
        _err(src, "particles.options", f"= {options!r}: expected a table of reader options")
    snap = read_bed(src, path, frame, fmt, options)
    count = p.take("count", int, snap.n_particles, check=lambda v: v > 0)
    if count != snap.n_particles:
        _err(src, "particles.count", f"= {count}, but {path} frame {frame} holds "
                                     f"{snap.n_particles} particles")
    shape = "sphere" if snap.is_sphere else "ellipsoid"
    given = p.take("shape", str, shape)
    if given != shape:
        _err(src, "particles.shape", f"= {given!r}, but the particles of {path} are {shape}s")
    size = snap.semi.max(axis=1)
    return ParticlesConfig(count=count, radius=(float(size.min()), float(size.max())),
                           region_lo=tuple(snap.x.min(axis=0)),
                           region_hi=tuple(snap.x.max(axis=0)), shape=shape, source=path,
                           frame=frame, format=fmt, options=dict(options))


_LAST_BED = {}      # the last bed read: the case, the placement and a restart's check share it


def read_bed(src, path, frame=-1, fmt=None, options=None):
    """The frame of a bed file a case starts from, as a stressgrid Snapshot (read once while
    the file is unchanged); a file that cannot be read is a ConfigError naming the case and
    the file."""
    import stressgrid as sg

    try:
        st = Path(path).stat()
        key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size, frame, fmt,
               repr(sorted((options or {}).items())))
    except OSError:
        key = None
    if key is not None and key in _LAST_BED:
        return _LAST_BED[key]
    try:
        snap = sg.read(path, format=fmt, frame=frame, **(options or {}))
    except (sg.StressgridError, OSError, ValueError, TypeError) as exc:
        _err(src, "particles.from", f"= {path!r} cannot be read: {exc}")
    _LAST_BED.clear()
    if key is not None:
        _LAST_BED[key] = snap
    return snap


def table_of(src, key, value, what):
    """A number, or [[t, value], ...] with ascending times: ((t, value), ...)."""
    if _is_number(value):
        value = [[0.0, value]]
    if not (isinstance(value, list) and value and all(
            isinstance(row, list) and len(row) == 2 and all(map(_is_number, row))
            for row in value)):
        _err(src, key, f"= {value!r}: expected a number ({what}) or a table [[t, value], ...]")
    table = tuple((float(t), float(v)) for t, v in value)
    if not all(map(math.isfinite, (x for row in table for x in row))):
        _err(src, key, f"= {value!r}: expected finite numbers")
    if any(b[0] <= a[0] for a, b in zip(table, table[1:])):
        _err(src, key, f"= {value!r}: the times must ascend")
    return table


def _motion(src, key, spec, cls, prescribed, unit, limit, limit_unit, servo):
    """(mode, table, gain, limit) of a [walls."name"] or [cell.x] table: ``prescribed`` (a
    speed or rate, in ``unit``) or ``stress`` (a servo, with ``gain`` and ``limit``)."""
    w = _Section(src, key, spec, cls)
    kinds = [k for k in (prescribed, "stress") if k in w.data]
    if len(kinds) != 1:
        _err(src, key, f"needs one of {prescribed} = ({unit}) or stress = (Pa, compression "
                       f"positive)")
    mode = kinds[0]
    table = table_of(src, f"{key}.{mode}", w.data.pop(mode),
                     unit.split(",")[0] if mode == prescribed else "Pa")
    gain = w.take("gain", float, check=lambda v: 0 < v <= 1, what="in (0, 1]")
    most = w.take(limit, float, check=lambda v: v > 0, what=f"> 0 ({limit_unit})")
    if mode == prescribed and ("gain" in spec or limit in spec):
        _err(src, key, f"gain and {limit} belong to {servo} (stress = ...)")
    w.done()
    return mode, table, gain, most


def _wall_motions(src, data, container):
    """[walls."name"] tables: each present wall that moves, with a velocity or a stress."""
    if not isinstance(data, dict):
        _err(src, "walls", "must be a table of walls, e.g. [walls.\"z+\"]")
    out = []
    for name, spec in data.items():
        key = f"walls.{name}"
        if name not in WALL_NAMES:
            _err(src, key, f"is not a wall, expected one of {', '.join(WALL_NAMES)}")
        if name not in container.walls:
            _err(src, key, f"moves a wall the container does not have (container.walls = "
                           f"{list(container.walls)})")
        out.append(WallMotion(name, *_motion(src, key, spec, WallMotion, "velocity",
                                             "m/s, into the sample", "max_speed", "m/s",
                                             "a servo wall")))
    return tuple(out)


def _cell_motions(src, data, container):
    """[cell.x] tables: each periodic axis that deforms, at a strain rate or to a stress."""
    if not isinstance(data, dict):
        _err(src, "cell", "must be a table of periodic axes, e.g. [cell.x]")
    out = []
    for axis, spec in data.items():
        key = f"cell.{axis}"
        if axis not in ("x", "y", "z"):
            _err(src, key, "is not an axis, expected x, y or z")
        if not container.periodic["xyz".index(axis)]:
            _err(src, key, f"deforms an axis the cell is not periodic along (container.periodic "
                           f"= {''.join(a for a, on in zip('xyz', container.periodic) if on)!r})")
        out.append(CellMotion(axis, *_motion(src, key, spec, CellMotion, "rate",
                                             "1/s, true strain rate, positive: extension",
                                             "max_rate", "1/s", "a stress-controlled axis")))
    if any(m.mode == "stress" for m in out):
        for a in range(3):
            if not container.periodic[a] and not {f"{'xyz'[a]}-", f"{'xyz'[a]}+"} <= \
                    set(container.walls):
                _err(src, "cell", f"a stress-controlled cell needs its volume: walls on both "
                                  f"sides of {'xyz'[a]} (container.walls), or periodic "
                                  f"{'xyz'[a]}")
    return tuple(out)


def from_dict(data: dict, source="<dict>") -> Case:
    src = source
    top = _Section(src, "", data)
    pos = lambda v: v > 0  # noqa: E731
    nonneg = lambda v: v >= 0  # noqa: E731

    m = _Section(src, "material", _table(top, "material"), MaterialConfig)
    material = MaterialConfig(
        youngs_modulus=m.take("youngs_modulus", float, check=pos, what="> 0 (Pa)"),
        poisson_ratio=m.take("poisson_ratio", float, check=lambda v: -1 < v < 0.5,
                             what="in (-1, 0.5)"),
        density=m.take("density", float, check=pos, what="> 0 (kg/m^3)"),
        friction=m.take("friction", float, check=nonneg, what=">= 0"),
        wall_friction=m.take("wall_friction", float, check=nonneg, what=">= 0"),
        damping_ratio=m.take("damping_ratio", float, check=nonneg, what=">= 0"),
        tangential_damping_ratio=m.take("tangential_damping_ratio", float, check=nonneg,
                                        what=">= 0"),
        limit_force=m.take("limit_force", bool),
        fixed_hertz_radius=m.take("fixed_hertz_radius", float, check=pos, what="> 0 (m)"),
        rolling_damping=m.take("rolling_damping", float, check=nonneg, what=">= 0"),
        local_damping=m.take("local_damping", float, check=lambda v: 0 <= v < 1,
                             what="in [0, 1)"),
        rolling_resistance=m.take("rolling_resistance", float, check=nonneg, what=">= 0"),
        rolling_resistance_damping=m.take("rolling_resistance_damping", float, check=nonneg,
                                          what=">= 0"))
    m.done()

    p = _Section(src, "particles", _table(top, "particles"), ParticlesConfig)
    if "from" in p.data:
        particles = _particles_from(src, p)
    else:
        count = p.take("count", int, check=pos, what="a positive integer")
        radius = _radius(src, p.data.pop("radius", None) if "radius" in p.data else
                         _err(src, "particles.radius", "is missing"))
        region = p.data.pop("region", None)
        if not isinstance(region, dict) or set(region) != {"lo", "hi"}:
            _err(src, "particles.region", "must be { lo = [x, y, z], hi = [x, y, z] }")
        r = _Section(src, "particles.region", region)
        rlo, rhi = r.take("lo", "vec3"), r.take("hi", "vec3")
        if not all(h > lo for lo, h in zip(rlo, rhi)):
            _err(src, "particles.region", "hi must exceed lo on every axis")
        particles = ParticlesConfig(
            count=count, radius=radius, region_lo=rlo, region_hi=rhi,
            seed=p.take("seed", int, check=nonneg, what="an integer >= 0"),
            placement=p.take("placement", str, check=lambda v: v in ("lattice", "random"),
                             what="'lattice' or 'random'"),
            lift=p.take("lift", float, check=nonneg, what=">= 0 (m)"),
            initial_speed=p.take("initial_speed", float, check=nonneg, what=">= 0 (m/s)"),
            shape=p.take("shape", str, check=lambda v: v in ("sphere", "ellipsoid"),
                         what="'sphere' or 'ellipsoid'"),
            aspect=_aspect(src, p.data.pop("aspect", [1.0, 1.0])))
    p.done()

    c = _Section(src, "container", _table(top, "container"), ContainerConfig)
    clo, chi = c.take("lo", "vec3"), c.take("hi", "vec3")
    if not all(h > lo for lo, h in zip(clo, chi)):
        _err(src, "container", "hi must exceed lo on every axis")
    periodic = c.data.pop("periodic", "")
    if not (isinstance(periodic, str) and set(periodic) <= set("xyz") and
            len(set(periodic)) == len(periodic)):
        _err(src, "container.periodic", f"= {periodic!r}: expected the periodic axes, e.g. "
                                        f"\"xy\" or \"xyz\"")
    # by default the five walls of an open box, less those across the periodic axes
    walls = c.data.pop("walls", [w for w in ["x-", "x+", "y-", "y+", "z-"]
                                 if not isinstance(periodic, str) or w[0] not in periodic])
    if not isinstance(walls, list) or any(not isinstance(w, str) or w not in WALL_NAMES
                                          for w in walls):
        _err(src, "container.walls", f"= {walls!r}: expected a list of {', '.join(WALL_NAMES)}")
    cylinder = c.data.pop("cylinder", None)
    if cylinder is not None:
        if not (isinstance(cylinder, dict) and set(cylinder) == {"radius"} and
                _is_number(cylinder["radius"]) and cylinder["radius"] > 0):
            _err(src, "container.cylinder", f"= {cylinder!r}: expected {{ radius = R }} (m)")
        cylinder = float(cylinder["radius"])
        if 2 * cylinder > min(chi[0] - clo[0], chi[1] - clo[1]) * (1 + 1e-12):
            _err(src, "container.cylinder", f"radius {cylinder:g} m does not fit the box "
                                            f"(its axis is the box's vertical centre line)")
        sides = [w for w in walls if w in ("x-", "x+", "y-", "y+")]
        if sides:
            _err(src, "container.walls", f"= {walls!r}: the cylinder is the side wall; leave "
                                         f"out {', '.join(sides)}")
    across = [w for w in walls if w[0] in periodic]
    if across:
        _err(src, "container.walls", f"= {walls!r}: the cell is periodic along "
                                     f"{periodic!r}; leave out {', '.join(across)}")
    if cylinder is not None and set(periodic) & {"x", "y"}:
        _err(src, "container.cylinder", "a cylinder wall cannot be periodic along x or y")
    container = ContainerConfig(
        lo=clo, hi=chi, walls=tuple(walls), cylinder=cylinder,
        periodic=tuple(a in periodic for a in "xyz"),
        youngs_modulus=c.take("youngs_modulus", float, check=pos, finite=False,
                              what="> 0 (Pa; inf for a rigid wall)"),
        poisson_ratio=c.take("poisson_ratio", float, check=lambda v: -1 < v < 0.5,
                             what="in (-1, 0.5)"))
    c.done()

    u = _Section(src, "run", _table(top, "run"), RunConfig)
    run = RunConfig(
        dt=u.take("dt", float, check=pos, what="> 0 (s)"),
        gravity=u.take("gravity", "vec3"),
        steps=u.take("steps", int, check=pos, what="a positive integer"),
        until_rest=u.take("until_rest", bool),
        rest_speed=u.take("rest_speed", float, check=pos, what="> 0 (m/s)"),
        rest_force=u.take("rest_force", float, check=pos, what="> 0"),
        max_time=u.take("max_time", float, check=pos, what="> 0 (s)"),
        check_every=u.take("check_every", int, check=pos, what="a positive integer"))
    u.done()
    if run.steps is None and not run.until_rest:
        _err(src, "run", "needs steps = N or until_rest = true")
    if run.until_rest and run.max_time is None and run.steps is None:
        _err(src, "run.max_time", "is needed with until_rest (a cap on simulated time)")

    o = _Section(src, "output", top.data.pop("output", {}), OutputConfig)
    given = "dir" in o.data
    out_dir = o.take("dir", str, check=lambda v: v.strip() != "",
                     what="a directory name")
    if given and Path(out_dir).exists() and not Path(out_dir).is_dir():
        _err(src, "output.dir", f"= {out_dir!r} is a file, expected a directory (or a new name)")
    output = OutputConfig(dir=out_dir,
                          every=o.take("every", int, check=nonneg, what=">= 0 steps"),
                          frames=o.take("frames", bool),
                          checkpoint_every=o.take("checkpoint_every", int, check=nonneg,
                                                  what=">= 0 steps"),
                          blocks=o.take("blocks", bool))
    o.done()

    q = _Section(src, "parallel", top.data.pop("parallel", {}), ParallelConfig)
    blocks = q.data.pop("blocks", "auto")
    if blocks == "auto":
        blocks = None
    elif not (isinstance(blocks, list) and len(blocks) == 3 and
              all(_is_number(v) and isinstance(v, int) and v > 0 for v in blocks)):
        _err(src, "parallel.blocks", f"= {blocks!r}: expected [px, py, pz] or \"auto\"")
    parallel = ParallelConfig(
        blocks=None if blocks is None else tuple(blocks),
        adaptive=q.take("adaptive", bool),
        balance=q.take("balance", str, check=lambda v: v in ("extent", "count"),
                       what="\"extent\" or \"count\""),
        rebalance_every=q.take("rebalance_every", int, check=nonneg, what=">= 0 steps"))
    q.done()

    g = _Section(src, "grid", top.data.pop("grid", {}), GridConfig)
    shape = g.data.pop("shape", [1, 1, 1])
    if not (isinstance(shape, list) and len(shape) == 3 and
            all(_is_number(v) and isinstance(v, int) and v > 0 for v in shape)):
        _err(src, "grid.shape", f"= {shape!r}: expected 3 positive integers [nx, ny, nz]")
    if math.prod(shape) > 10_000_000:
        _err(src, "grid.shape", f"= {shape!r} makes {math.prod(shape):,} cells, expected at most "
                                f"10,000,000")
    grid = GridConfig(shape=tuple(shape),
                      bounds=g.take("bounds", str,
                                    check=lambda v: v in ("particles", "container"),
                                    what="'particles' or 'container'"),
                      formula=_formula(src, g.take("formula", str)),
                      kernel=g.take("kernel", str, default=None,
                                    check=lambda v: v in ("lucy", "gaussian", "heaviside"),
                                    what="'lucy', 'gaussian' or 'heaviside'"),
                      width=g.take("width", float, default=None, check=pos, what="> 0 (m)"),
                      dims=g.take("dims", str,
                                  check=lambda v: v in ("xyz", "xy", "xz", "yz", "x", "y", "z",
                                                        "0"),
                                  what="one of xyz, xy, xz, yz, x, y, z, 0"))
    g.done()
    if grid.width is not None and grid.kernel is None:
        _err(src, "grid.width", "is given without [grid] kernel (coarse-graining's width)")
    if grid.kernel is not None and any(
            grid.shape[a] != 1 for a in range(3) if "xyz"[a] not in grid.dims):
        _err(src, "grid.shape", f"= {list(grid.shape)!r}: with dims = {grid.dims!r} the averaged "
                                f"axes take 1 point (e.g. [1, 1, 40] for dims = 'z')")

    trim = None
    if "trim" in top.data:
        t = _Section(src, "trim", top.data.pop("trim"), TrimConfig)
        trim = TrimConfig(height=t.take("height", float, check=pos, what="> 0 (m)"),
                          settle=t.take("settle", bool))
        t.done()
    walls = _wall_motions(src, top.data.pop("walls", {}), container)
    cell = _cell_motions(src, top.data.pop("cell", {}), container)
    top.done()
    if material.rolling_damping > 0 and particles.shape != "ellipsoid":
        _err(src, "material.rolling_damping", "applies to ellipsoid contacts only "
                                               "(particles.shape = \"ellipsoid\")")
    return Case(material, particles, container, run, output, grid, trim, parallel, source,
                walls, cell)


def load(path) -> Case:
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file, expected a case file (TOML)") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, expected a case file (TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc}), expected a case file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not UTF-8 text, expected a case file (TOML)") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read ({exc.strerror or exc}), expected a readable "
                          f"case file") from None
    return from_dict(data, source=str(p))
