"""Generic tables: CSV/TSV, Parquet or HDF5 tables with the canonical columns of
docs/formats.md#canonical-columns, or with
the user's own column names mapped by a small TOML file.

A mapping file names, per table, the source column of each canonical column, optionally with a
unit factor (canonical value = factor × source value) or a constant value::

    [particles]
    id = "ID"
    x = { column = "PosX", factor = 1e-3 }       # mm -> m
    y = { column = "PosY", factor = 1e-3 }
    z = { column = "PosZ", factor = 1e-3 }
    radius = { column = "Diameter", factor = 0.5e-3 }
    density = { value = 2650.0 }

    [contacts]
    i = "P1"
    j = "P2"
    fx = "Fx"                                     # ... and so on

    [wall_contacts]
    i = "P"

Canonical columns the mapping does not name are taken from the table as they are.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError, ReadError, display_name
from ..output.files import atomic_output, check_targets
from ..snapshot import CONTACT_COLUMNS, PARTICLE_COLUMNS, WALL_COLUMNS
from ._registry import register_reader
from .base import Reader

SECTIONS = {"particle": "particles", "contact": "contacts", "wall contact": "wall_contacts"}
REQUIRED = {"particle": ("id", "x", "y", "z"),
            "contact": ("i", "j", "cx", "cy", "cz", "fx", "fy", "fz"),
            "wall contact": ("i", "cx", "cy", "cz", "fx", "fy", "fz")}


#: the canonical columns of each table, by the table's name in messages
CANONICAL = {"particle": PARTICLE_COLUMNS, "contact": CONTACT_COLUMNS,
             "wall contact": WALL_COLUMNS}


def sniff(head: bytes, path) -> bool:
    first = head.split(b"\n", 1)[0].decode(errors="replace")
    names = {c.strip() for c in first.replace("\t", ",").split(",")}
    return {"id", "x", "y", "z"} <= names or head[:4] == b"PAR1"


def load_mapping(path) -> dict:
    """Read and check a TOML mapping file."""
    import tomllib

    p = Path(path)
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ReadError(p, f"not valid TOML ({exc})") from None
    canonical = {SECTIONS[what]: cols for what, cols in CANONICAL.items()}
    for section, entries in data.items():
        if section not in SECTIONS.values():
            raise ReadError(p, f"unknown section [{section}]",
                            expected="[particles], [contacts] or [wall_contacts]")
        if not isinstance(entries, dict):
            raise ReadError(p, f"'{section}' = {entries!r} is a value, expected a table "
                               f"[{section}] of column mappings")
        for key, spec in entries.items():
            if key not in canonical[section]:
                raise ReadError(p, f"[{section}] {key}: not a canonical column",
                                expected="one of " + ", ".join(canonical[section]))
            ok = isinstance(spec, str) or (isinstance(spec, dict) and (
                ("column" in spec and set(spec) <= {"column", "factor"}) or set(spec) == {"value"}))
            if not ok:
                raise ReadError(p, f"[{section}] {key} = {spec!r} is not a column mapping",
                                expected='"NAME", { column = "NAME", factor = F } or '
                                         '{ value = V }')
            if isinstance(spec, dict) and not isinstance(spec.get("column", ""), str):
                raise ReadError(p, f"[{section}] {key}: column = {spec['column']!r}",
                                expected="a column name (a string)")
            for num in ("factor", "value"):
                if isinstance(spec, dict) and num in spec:
                    v = spec[num]
                    if isinstance(v, bool) or not isinstance(v, (int, float)) or \
                            not np.isfinite(v):
                        raise ReadError(p, f"[{section}] {key}: {num} = {v!r}",
                                        expected="a finite number")
    return data


def _raw(path: Path, key=None) -> tuple[pd.DataFrame, bool]:
    """The table as read, and whether its rows are text lines (for line numbers)."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            return pd.read_parquet(path), False
        if suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(path, "r") as f:
                g = f[key] if key else f
                cols = {k: g[k][()] for k in g if hasattr(g[k], "shape")}
            return pd.DataFrame({k: (v.astype(str) if v.dtype.kind in "SO" else v)
                                 for k, v in cols.items()}), False
        sep = "\t" if suffix == ".tsv" else ","
        return pd.read_csv(path, sep=sep, skipinitialspace=True), True
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError,
            ValueError, KeyError) as exc:
        raise ReadError(path, f"not a readable table ({str(exc).splitlines()[0]})") from None


def _load(path: Path, what: str, mapping=None, key=None) -> pd.DataFrame:
    raw, text = _raw(path, key)
    raw.columns = [str(c).strip() for c in raw.columns]
    section = (mapping or {}).get(SECTIONS[what], {})
    df = pd.DataFrame(index=raw.index)
    factors = {}
    used = set()
    for canon, spec in section.items():
        if isinstance(spec, dict) and "value" in spec:
            df[canon] = spec["value"]
            continue
        src = spec if isinstance(spec, str) else spec["column"]
        if src not in raw.columns:
            raise ReadError(path, f"the mapping names column '{src}' for '{canon}', which the "
                                  f"{what} table does not have", line=1 if text else None,
                            expected="one of " + ", ".join(raw.columns[:12]))
        df[canon] = raw[src]
        used.add(src)
        if isinstance(spec, dict) and "factor" in spec:
            factors[canon] = float(spec["factor"])
    for col in raw.columns:
        if col not in df.columns and col not in used:
            df[col] = raw[col]
    required = REQUIRED[what]
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ReadError(path, f"the {what} table has no column '{missing[0]}'",
                        line=1 if text else None,
                        expected="columns " + ", ".join(required) + " (or a mapping file)")
    positions = list(raw.columns)
    for col in df.columns:
        if col == "wall":
            continue
        values = pd.to_numeric(df[col], errors="coerce")
        bad = values.isna() & df[col].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            src = next((s if isinstance(s, str) else s.get("column")
                        for c, s in section.items() if c == col), col)
            column = positions.index(src) + 1 if src in positions else None
            raise ReadError(path, f"value {df[col].iloc[row]!r} is not a number",
                            line=row + 2 if text else None, column=column,
                            expected=f"a number in column '{src}'")
        missing = values.isna().to_numpy()
        if missing.any() and col in CANONICAL[what]:
            row = int(np.flatnonzero(missing)[0])
            src = next((s if isinstance(s, str) else s.get("column")
                        for c, s in section.items() if c == col), col)
            column = positions.index(src) + 1 if src in positions else None
            raise ReadError(path, f"column '{src}' is empty or NaN", line=row + 2 if text else
                            None, column=column, expected="a number")
        df[col] = values * factors.get(col, 1.0)
    return df


@register_reader("table", extensions=(".csv", ".tsv", ".parquet"), sniff=sniff,
                 description="tables (CSV, TSV, Parquet, HDF5 datasets) with the canonical "
                             "columns or a TOML mapping= (particles, then contacts= and walls= "
                             "files)")
class TableReader(Reader):
    """Generic tables: one frame."""

    def __init__(self, path, contacts=None, walls=None, mapping=None, gravity=(0.0, 0.0, -9.81),
                 **meta):
        extra = sorted(set(meta) - {"periodic", "domain", "time", "step"})
        if extra:
            from .base import unknown_options_message
            raise InputError(unknown_options_message(type(self), extra)[:-1]
                             + ", periodic, domain, time, step)")
        super().__init__(path, contacts, walls)
        self.mapping = load_mapping(mapping) if mapping is not None else None
        self.gravity = gravity
        self.meta = meta

    def _count_frames(self):
        return 1

    def _read_frame(self, k):
        particles = _load(Path(self.path), "particle", self.mapping)
        cdf = _load(Path(self.contacts_path), "contact", self.mapping) \
            if self.contacts_path is not None else None
        wdf = _load(Path(self.walls_path), "wall contact", self.mapping) \
            if self.walls_path is not None else None
        meta = dict(self.meta)
        files = [display_name(f) for f in (self.path, self.contacts_path, self.walls_path)
                 if f is not None]
        meta.setdefault("source", {"format": "table", "files": files})
        return self._snapshot(particles, cdf, wdf, gravity=self.gravity, **meta)


def write(directory, snap, overwrite=False, kind="csv"):
    """Write the particle, contact and wall-contact tables into ``directory`` (CSV or Parquet)."""
    if kind not in ("csv", "parquet"):
        raise InputError(f"table kind: got {kind!r}, expected 'csv' or 'parquet'")
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: is a file, expected a directory for the tables")
    ext = "." + kind
    out = {"particles" + ext: snap.particles, "contacts" + ext: snap.contacts}
    if snap.has_wall_contacts:
        out["walls" + ext] = snap.wall_contacts
    check_targets([d / name for name in out], overwrite)
    written = []
    for name, df in out.items():
        with atomic_output(d / name, overwrite) as tmp:
            if kind == "csv":
                df.to_csv(tmp, index=False, float_format="%.17g")
            else:
                df.to_parquet(tmp, index=False)
        written.append(d / name)
    return written
