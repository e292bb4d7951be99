"""The ``stressgrid`` command line. Every command calls only the public API."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import stressgrid as sg
from stressgrid.coarse import DIMS, KERNELS, _bounds_of
from stressgrid.field import COMPONENTS
from stressgrid.output import write_csv


class UsageError(sg.InputError):
    """A command-line usage error (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``stressgrid: error: ...``, exit 2), no usage dump."""

    def error(self, message):
        sys.stderr.write(f"stressgrid: error: {message} (see `{self.prog} --help`)\n")
        sys.exit(2)


#: options whose value is a comma-separated number list that may start with '-'
NUMBER_LISTS = ("--region", "--bounds", "--box", "--origin", "--probe")


def _join_number_lists(argv):
    """``--region -0.001,0,...`` -> ``--region=-0.001,0,...`` (argparse would take the value
    for an option because it starts with '-')."""
    out = []
    k = 0
    while k < len(argv):
        a = argv[k]
        if a in NUMBER_LISTS and k + 1 < len(argv) and argv[k + 1].startswith("-") and \
                len(argv[k + 1]) > 1 and (argv[k + 1][1].isdigit() or argv[k + 1][1] == "."):
            out.append(f"{a}={argv[k + 1]}")
            k += 2
            continue
        out.append(a)
        k += 1
    return out


def _floats(text, n, name):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{name}: {text!r} is not {n} comma-separated numbers") from None
    if len(vals) != n:
        raise UsageError(f"{name}: got {len(vals)} numbers in {text!r}, expected {n}")
    if not all(np.isfinite(vals)):
        raise UsageError(f"{name}: {text!r} holds a NaN or inf, expected finite numbers")
    return vals


def _lo_hi(text, name):
    v = _floats(text, 6, name)
    lo, hi = v[:3], v[3:]
    if not all(b > a for a, b in zip(lo, hi)):
        raise UsageError(f"{name}: {text!r} is not x0,y0,z0,x1,y1,z1 with x1 > x0, y1 > y0 "
                         f"and z1 > z0")
    return lo, hi


def _shape(text, name="--shape"):
    parts = text.lower().split("x")
    try:
        shape = tuple(int(p) for p in parts)
    except ValueError:
        raise UsageError(f"{name}: {text!r} is not NXxNYxNZ (e.g. 3x3x4)") from None
    if len(shape) != 3 or min(shape) < 1:
        raise UsageError(f"{name}: {text!r} is not NXxNYxNZ with positive integers")
    try:
        sg.Grid((0, 0, 0), (1, 1, 1), shape)
    except sg.InputError as exc:
        raise UsageError(f"{name}: {exc}") from None
    return shape


def _bounds(text):
    if text is None:
        return None
    return _lo_hi(text, "--bounds")


def _number(text, conv, ok, expected):
    """An argparse type: ``conv(text)`` that passes ``ok``, else a one-line usage error."""
    try:
        v = conv(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not ok(v):
        raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
    return v


def _positive_volume(text):
    tiny = np.finfo(float).tiny
    return _number(text, float, lambda v: np.isfinite(v) and v >= tiny,
                   f"a positive, finite volume in m^3 (at least {tiny:.3g})")


def _positive_int(text):
    return _number(text, int, lambda v: v >= 1, "a positive integer")


def _finite_float(text):
    return _number(text, float, np.isfinite, "a finite number")


def _finite_floats(text):
    """One finite number or several, comma-separated."""
    return [_finite_float(v) for v in text.split(",")]


def _slice(text):
    axis, eq, value = text.partition("=")
    if axis.strip().lower() not in ("x", "y", "z") or (eq and not value.strip()):
        raise argparse.ArgumentTypeError(f"{text!r}: expected AXIS or AXIS=VALUE with AXIS one "
                                         f"of x, y, z (e.g. y or y=0.015)")
    if eq:
        _finite_float(value)
    return text


def _formula_list(text):
    if text == "all":
        return sg.FORMULAS
    names = tuple(n.strip() for n in text.split(","))
    for n in names:
        if n not in sg.FORMULAS:
            raise argparse.ArgumentTypeError(f"unknown formula {n!r}, expected 'all' or names "
                                             f"of {', '.join(sg.FORMULAS)}")
    return names


def _frame_range(text):
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"{text!r} is not START:STOP[:STEP] (e.g. 0:100:10)")
    try:
        vals = [int(v) if v.strip() else None for v in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not START:STOP[:STEP] with whole "
                                         f"numbers (e.g. 0:100:10)") from None
    if len(vals) == 3 and vals[2] is not None and vals[2] < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: STEP must be a positive whole number")
    return slice(*vals)


def _frame_index(reader, k):
    n = len(reader)
    if not -n <= k < n:
        raise UsageError(f"--frame: {k} does not exist ({n} frame{'s' if n != 1 else ''}: "
                         f"0 .. {n - 1}, or -1 for the last)")
    return k


def _targets(args, *paths, suffixes=None):
    """Check every output of a command before anything is computed or written: one that
    exists (without --force), a directory, a bad suffix or the same path twice is refused."""
    from stressgrid.output import check_target

    seen = set()
    for flag, path, _ in paths:
        if path is not None:
            key = Path(path).resolve()
            if key in seen:
                raise UsageError(f"{flag}: {path} is named twice as an output")
            seen.add(key)
    out = []
    for flag, path, allowed in paths:
        if path is None:
            out.append(None)
            continue
        p = Path(path)
        if str(path).endswith(("/", "\\")) or p.is_dir():
            raise UsageError(f"{flag}: {p} is a directory, expected a file name")
        if allowed and p.suffix.lower() not in allowed:
            raise UsageError(f"{flag}: {p.name}: expected a file name ending in "
                             f"{', '.join(allowed)}")
        out.append(check_target(p, args.force))
    return out


def _load(args):
    with _open_input(args) as reader:
        return reader[_frame_index(reader, getattr(args, "frame", -1))]


def _open_input(args):
    from stressgrid.io import open as _open

    walls = True if args.walls == "bodies" else args.walls      # YADE: non-sphere bodies
    return _open(args.input, format=args.format, contacts=args.contacts, walls=walls,
                 **_options(args))


def _options(args):
    """The reader options the flags give, each checked against the format that will read."""
    from stressgrid.io import format_of, format_specs, reader_options

    if args.format is not None and args.format not in format_specs():
        raise UsageError(f"--format: unknown format {args.format!r}, expected one of "
                         f"{', '.join(format_specs())} (see `stressgrid formats`)")
    options = {}
    flags = {}
    if args.box:
        if args.walls != "infer":
            raise UsageError("--box: only used with --walls infer (the container whose faces "
                             "are the walls)")
        lo, hi = _lo_hi(args.box, "--box")
        options["box"] = (lo, hi)
    if args.faces:
        if args.walls != "infer":
            raise UsageError("--faces: only used with --walls infer")
        options["faces"] = tuple(f.strip() for f in args.faces.split(","))
    if args.walls == "infer" and not args.box:
        raise UsageError("--walls infer needs --box x0,y0,z0,x1,y1,z1 (the container)")
    if args.units:
        options["units"] = args.units
        flags["units"] = "--units"
    if args.script:
        options["input"] = args.script
        flags["input"] = "--script"
    if args.density is not None:
        if not (np.isfinite(args.density) and args.density > 0):
            raise UsageError(f"--density: got {args.density:g}, expected a positive number "
                             f"(kg/m^3)")
        options["density"] = args.density
        flags["density"] = "--density"
    if getattr(args, "mapping", None):
        options["mapping"] = args.mapping
        flags["mapping"] = "--mapping"
    if args.gravity is not None:
        options["gravity"] = tuple(_floats(args.gravity, 3, "--gravity"))
        flags["gravity"] = "--gravity"
    for key, flag in (("keywords", "--keywords"), ("wall_keywords", "--wall-keywords"),
                      ("wall_names", "--wall-names")):
        value = getattr(args, key)
        if value is not None:
            words = value.split()
            if not words:
                raise UsageError(f"{flag}: got an empty list, expected words separated by "
                                 f"spaces (quote them)")
            options[key] = words
            flags[key] = flag
    if args.computes is not None:
        options["computes"] = _computes(args.computes)
        flags["computes"] = "--computes"
    if args.cell is not None:
        options["cell"] = tuple(_floats(args.cell, 3, "--cell"))
        flags["cell"] = "--cell"
    if args.normal_only:
        options["normal_only"] = True
        flags["normal_only"] = "--normal-only"
    if args.periodic is not None:
        axes = args.periodic.replace(",", "").strip().lower()
        if not axes or set(axes) - set("xyz") or len(set(axes)) != len(axes):
            raise UsageError(f"--periodic: got {args.periodic!r}, expected the periodic axes, "
                             f"e.g. x or x,z")
        options["periodic"] = axes
        flags["periodic"] = "--periodic"
    first = Path(args.input) if isinstance(args.input, (str, Path)) else None
    if flags and first is not None and first.is_file():
        cls = format_of(first, args.format).cls
        known = reader_options(cls)
        for key, flag in flags.items():
            if key not in known:
                raise UsageError(f"{flag}: does not apply to format '{cls.format_name}' "
                                 f"(a {cls.format_name} input takes "
                                 f"{_flags_of(known) or 'none of the reader flags'})")
    return options


def _computes(text):
    """``--computes "ID:kw1,kw2;ID2:kw"``: the keywords of each compute pair/local."""
    out = {}
    for part in text.split(";"):
        part = part.strip()
        if not part:
            continue
        name, sep, words = part.partition(":")
        if not sep or not name.strip() or not words.strip():
            raise UsageError(f"--computes: {part!r} is not ID:keyword,keyword,... (e.g. "
                             f"--computes 'pl:fx,fy,fz,p1,p2,p3')")
        out[name.strip()] = [w.strip() for w in words.replace(",", " ").split()]
    if not out:
        raise UsageError("--computes: expected ID:keyword,keyword,... (e.g. --computes "
                         "'pl:fx,fy,fz,p1,p2,p3')")
    return out


def _flags_of(known):
    names = {"units": "--units", "input": "--script", "density": "--density",
             "mapping": "--mapping", "gravity": "--gravity", "keywords": "--keywords",
             "wall_keywords": "--wall-keywords", "wall_names": "--wall-names",
             "computes": "--computes", "cell": "--cell", "periodic": "--periodic",
             "normal_only": "--normal-only"}
    return ", ".join(names[k] for k in known if k in names)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if np.isfinite(f) else str(f)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ---------------------------------------------------------------- commands
def cmd_compare(args):
    (out,) = _targets(args, ("-o", args.output, None))
    region = sg.Box(*_lo_hi(args.region, "--region")) if args.region else None
    origin = _floats(args.origin, 3, "--origin")
    snap = _load(args)
    table = sg.compare(snap, formulas=args.formulas, region=region, volume=args.volume,
                       origin=origin, kinematics=args.kinematics)
    reg = region or sg.default_region(snap)
    checks = sg.self_checks(snap)
    report = {
        "region": {"lo": reg.lo.tolist(), "hi": reg.hi.tolist(), "volume": table.attrs["volume"]},
        "counts": table.attrs["counts"],
        "formulas": {n: {"sigma": table.loc[n, ["s_" + c for c in COMPONENTS]].to_numpy(
            dtype=float).reshape(3, 3).tolist(), "rai": float(table.loc[n, "rai"])}
            for n in table.index},
        "checks": checks,
    }
    if args.json:
        text = json.dumps(_jsonable(report), indent=2)
    elif args.csv:
        text = table.to_csv(float_format="%.9g")
    else:
        text = _text_report(report, table, markdown=args.markdown, origin=origin)
    _emit(text, out, args.force)


def _text_report(report, table, markdown=False, origin=(0, 0, 0)):
    lines = []
    r = report["region"]
    c = report["counts"]
    ck = report["checks"]
    lo = ", ".join(f"{v:.6g}" for v in r["lo"])
    hi = ", ".join(f"{v:.6g}" for v in r["hi"])
    lines.append(f"region  [{lo}] .. [{hi}] m,  V = {r['volume']:.6g} m^3,  origin "
                 f"({', '.join(f'{v:g}' for v in origin)})")
    lines.append(f"counts  particles {c['particles']}, internal contacts {c['internal']}, "
                 f"external contacts {c['external']}, wall contacts {c['wall']}")
    lines.append(f"checks  max unbalanced force {ck['max_unbalanced']:.3g} x weight, rms speed "
                 f"{ck['rms_speed']:.3g} m/s: {'at rest' if ck['at_rest'] else 'NOT at rest'}")
    if "units_hint" in ck:
        lines.append(f"units   {ck['units_hint']}")
    lines.append("stress in Pa, tension positive, force index first; RAI in percent")
    lines.append("")
    if markdown:
        lines.append("| formula | " + " | ".join("σ_" + k for k in COMPONENTS) + " | RAI (%) |")
        lines.append("|---" * 11 + "|")
        for n in table.index:
            row = table.loc[n]
            lines.append(f"| {n} | " + " | ".join(f"{row['s_' + k]:.4g}" for k in COMPONENTS)
                         + f" | {100 * row['rai']:.3g} |")
        return "\n".join(lines) + "\n"
    for n in table.index:
        s = table.loc[n, ["s_" + k for k in COMPONENTS]].to_numpy(dtype=float).reshape(3, 3)
        rai = 100 * table.loc[n, "rai"]
        for k in range(3):
            label = f"{n:<9}" if k == 0 else " " * 9
            tail = f"   RAI {rai:8.3f} %" if k == 0 else ""
            lines.append(f"{label} " + " ".join(f"{v:12.4e}" for v in s[k]) + tail)
        lines.append("")
    return "\n".join(lines)


def _emit(text, out, force=False):
    from stressgrid.output import atomic_output

    if out is None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        with atomic_output(out, force) as tmp:
            tmp.write_text(text)
        print(f"wrote {out}", file=sys.stderr)


def cmd_grid(args):
    from stressgrid.output import atomic_output

    (out,) = _targets(args, ("-o", args.output, (".vti", ".csv", ".parquet", ".h5", ".hdf5")))
    shape = _shape(args.shape)
    bounds = _bounds(args.bounds)
    comm = _mpi_world()
    if args.chunk is not None or comm is not None:
        # the contacts read and summed chunk by chunk; under mpiexec each rank reads and sums
        # its share of the contact blocks (of the file's bytes, for LAMMPS and LIGGGHTS dumps)
        with _open_input(args) as reader:
            snap = reader.stream(chunk_rows=args.chunk or 1_000_000)
    else:
        snap = _load(args)
    field = sg.grid_stress(snap, args.formula, shape, bounds=bounds, comm=comm, whole=True)
    whole = field.whole
    if comm is not None and comm.Get_rank() != 0:
        return                      # every rank has the field; rank 0 writes and reports
    if out is not None:
        suffix = out.suffix.lower()
        if suffix == ".vti":
            field.to_vtk(out, overwrite=args.force)
        elif suffix in (".h5", ".hdf5"):
            field.to_h5(out, overwrite=args.force)
        elif suffix == ".csv":
            write_csv(field.to_frame(), out, args.force)
        else:
            with atomic_output(out, args.force) as tmp:
                field.to_frame().to_parquet(tmp, index=False)
    zz = field.component("zz")[field.count > 0]
    rai = np.where(field.count > 0, field.rai(), -1)
    worst = np.unravel_index(int(np.argmax(rai)), field.shape)
    dev = np.linalg.norm(field.total() - whole) / max(np.linalg.norm(whole), 1e-300)
    print(f"{args.formula} on a {'x'.join(map(str, shape))} grid over "
          f"{field.grid.lo.round(6).tolist()} .. {field.grid.hi.round(6).tolist()} m: "
          f"{int((field.count > 0).sum())} of {field.count.size} cells hold particles")
    if zz.size:
        print(f"sigma_zz from {zz.min():.4g} to {zz.max():.4g} Pa; largest RAI "
              f"{100 * rai[worst]:.3g} % in cell {tuple(int(i) for i in worst)}")
    print(f"whole-region check: volume-weighted sum of cells vs whole region differs by "
          f"{dev:.2e} (relative)" + ("" if args.formula in sg.ADDITIVE else
                                     f"; {args.formula} is not additive over cells"))
    if out is not None:
        print(f"wrote {out}", file=sys.stderr)


def cmd_sweep(args):
    out, plot = _targets(args, ("-o", args.output, (".csv",)), ("--plot", args.plot, (".png",)))
    shapes = [_shape(s, "--shapes") for s in args.shapes.split(",")]
    probes = "center" if args.probe == "center" else [_floats(args.probe, 3, "--probe")]
    bounds = _bounds(args.bounds)
    snap = _load(args)
    lo, hi = bounds if bounds is not None else snap.extent()
    if probes != "center" and not all(a <= v <= b for a, v, b in zip(lo, probes[0], hi)):
        raise UsageError(f"--probe: {args.probe} is outside the grid bounds "
                         f"[{', '.join(f'{v:.6g}' for v in lo)}] .. "
                         f"[{', '.join(f'{v:.6g}' for v in hi)}]")
    table = sg.sweep(snap, args.formula, shapes, probes=probes, bounds=bounds)
    cols = ["shape", "count"] + ["s_" + c for c in COMPONENTS] + ["rai", "whole_region_check"]
    if out is not None:
        write_csv(table, out, args.force)
        print(f"wrote {out}", file=sys.stderr)
    else:
        print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    if plot is not None:
        from stressgrid.output.plots import plot_sweep
        plot_sweep(table, plot, overwrite=args.force)
        print(f"wrote {plot}", file=sys.stderr)


def cmd_plot(args):
    from stressgrid.output.plots import plot_slice

    from stressgrid.output.plots import parse_slice

    (out,) = _targets(args, ("-o", args.output, (".png",)))
    shape = _shape(args.shape)
    bounds = _bounds(args.bounds)
    snap = _load(args)
    field = sg.grid_stress(snap, args.formula, shape, bounds=bounds)
    if args.isosurface is not None:
        from stressgrid.output.plots import isosurface_range, plot_isosurface

        lo, hi = isosurface_range(field, args.component)
        for value in args.isosurface:
            if not lo <= value <= hi:
                raise UsageError(f"--isosurface: {value:g} Pa is outside the field's range of "
                                 f"sigma_{args.component} ({lo:.4g} .. {hi:.4g} Pa)")
        values = args.isosurface[0] if len(args.isosurface) == 1 else args.isosurface
        plot_isosurface(field, out, values, component=args.component, overwrite=args.force)
    else:
        try:
            parse_slice(args.slice, field.grid)
        except sg.InputError as exc:
            raise UsageError(str(exc)) from None
        plot_slice(field, out, component=args.component, slice_=args.slice, style=args.style,
                   overwrite=args.force)
    print(f"wrote {out}", file=sys.stderr)


def cmd_series(args):
    from stressgrid.output import Progress
    from stressgrid.output.plots import plot_series, plot_slice, slice_range

    out, plot, pvd = _targets(args, ("-o", args.output, (".csv",)),
                              ("--plot", args.plot, (".png",)), ("--pvd", args.pvd, (".pvd",)))
    shape = _shape(args.shape)
    if args.bounds in ("follow", "fixed"):
        bounds = args.bounds
    else:
        bounds = _bounds(args.bounds)
    if (args.vmin is not None or args.vmax is not None or args.own_scale) and not args.movie:
        raise UsageError("--vmin/--vmax/--own-scale: only used with --movie (the slice images)")
    if args.own_scale and (args.vmin is not None or args.vmax is not None):
        raise UsageError("--own-scale: not with --vmin/--vmax (which set one scale for all)")
    # without --vmin/--vmax the images share one scale: the range over every frame's slice,
    # so they are drawn once every field is known
    shared = args.movie and not args.own_scale and args.vmin is None and args.vmax is None
    pending = []
    if args.vmin is not None and args.vmax is not None and not args.vmin < args.vmax:
        raise UsageError(f"--vmin {args.vmin:g} is not below --vmax {args.vmax:g}")
    movie = Path(args.movie) if args.movie else None
    if movie is not None:
        if movie.exists() and not movie.is_dir():
            raise UsageError(f"--movie: {movie} is a file, expected a directory")
        movie.mkdir(parents=True, exist_ok=True)
    reader = _open_input(args)

    vti_dir = pvd.with_suffix("") if pvd is not None else None

    def vti_of(k):
        return vti_dir / f"{vti_dir.name}_{k:06d}.vti"

    def draw(k, snap, field):
        if pvd is not None:
            field.to_vtk(vti_of(run_frame[k]), overwrite=args.force)
        if movie is not None:
            title = (f"{args.formula} σ_{args.component}, frame {run_frame[k]}"
                     + (f", t = {snap.meta['time']:.4g} s" if snap.meta.get("time") is not None
                        else ""))
            if shared:
                pending.append((k, field, title))
            else:
                picture(k, field, title, args.vmin, args.vmax)

    def picture(k, field, title, vmin, vmax):
        plot_slice(field, movie / f"frame_{run_frame[k]:06d}.png", component=args.component,
                   slice_=args.slice, overwrite=args.force, vmin=vmin, vmax=vmax, title=title)

    comm = _mpi_world()
    rank, size = (comm.Get_rank(), comm.Get_size()) if comm is not None else (0, 1)
    with reader:
        chosen = range(len(reader))
        frames = reader
        if args.frames is not None:
            chosen = chosen[args.frames]
            if not len(chosen):
                raise UsageError(f"--frames: selects no frame of the {len(reader)}")
            frames = reader[args.frames]
        run_frame = list(chosen)
        if pvd is not None:             # every per-frame file checked before any work
            from stressgrid.output import check_target

            vti_dir.mkdir(parents=True, exist_ok=True)
            for k in range(0, len(chosen), args.every):
                check_target(vti_of(run_frame[k]), args.force)
        indices = range(0, len(chosen), args.every)
        with Progress(len(indices[rank::size]), "frames",
                      "series " if size == 1 else f"series (rank {rank} of {size}) ",
                      enabled=rank == 0) as bar:
            table = sg.series(frames, args.formula, shape, bounds=bounds, every=args.every,
                              progress=bar.update, on_field=draw, jobs=args.jobs, comm=comm)
        if shared:
            ranges = [r for r in (slice_range(f, args.component, args.slice)
                                  for _, f, _ in pending) if r is not None]
            lo = min((r[0] for r in ranges), default=np.inf)
            hi = max((r[1] for r in ranges), default=-np.inf)
            if comm is not None:            # every rank's frames share the scale
                from mpi4py import MPI

                lo = comm.allreduce(lo, op=MPI.MIN)
                hi = comm.allreduce(hi, op=MPI.MAX)
            scale = (lo, hi) if lo < hi else (None, None)
            for k, f, title in pending:
                picture(k, f, title, *scale)
    if table is None:           # an MPI rank other than 0: rank 0 writes
        return
    if args.frames is not None:     # the frame numbers of the run, not of the selection
        table["frame"] = np.asarray(chosen)[table["frame"].to_numpy()]
    if out is not None:
        write_csv(table, out, args.force)
        print(f"wrote {out}", file=sys.stderr)
    else:
        cols = ["frame", "step", "time", "ix", "iy", "iz", "count", "s_zz", "rai"]
        print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    if plot is not None:
        plot_series(table, plot, component=args.component, overwrite=args.force)
        print(f"wrote {plot}", file=sys.stderr)
    if pvd is not None:
        from stressgrid.output.vtk import write_pvd

        first = table.drop_duplicates("frame")
        times = first["time"] if first["time"].notna().all() else (
            first["step"] if first["step"].notna().all() else first["frame"])
        write_pvd([(t, vti_of(int(k))) for t, k in zip(times, first["frame"])], pvd,
                  overwrite=args.force)
        print(f"wrote {pvd} ({len(first)} frames in {vti_dir}/)", file=sys.stderr)
    if movie is not None:
        print(f"wrote {len(table['frame'].unique())} frames into {movie}/", file=sys.stderr)


def _cg_mesh(text):
    try:
        vals = [int(v) for v in text.lower().split("x")]
    except ValueError:
        raise UsageError(f"--mesh: got {text!r}, expected N or NxM or NxMxK (points along the "
                         f"kept axes)") from None
    return vals[0] if len(vals) == 1 else tuple(vals)


def cmd_cg(args):
    from stressgrid.output import Progress, check_target
    from stressgrid.output.cg import plot_cg, write_cg

    out, plot, pvd = _targets(args, ("-o", args.output, (".vti", ".csv", ".parquet")),
                              ("--plot", args.plot, (".png",)), ("--pvd", args.pvd, (".pvd",)))
    if args.time_width is not None and args.at is None:
        raise UsageError("--time-width: needs --at T (the time the field is smoothed about)")
    if args.pvd and (args.average or args.time_width is not None):
        raise UsageError("--pvd: one field per frame; not with --average or --time-width")
    kw = dict(mesh=_cg_mesh(args.mesh), bounds=_bounds(args.bounds), dims=args.dims,
              cutoff=args.cutoff)
    averaged = args.average or args.time_width is not None
    with _open_input(args) as reader:
        if args.frames is None:
            k = _frame_index(reader, args.frame) % len(reader)
            chosen, frames = [k], [reader[k]]
        else:
            chosen = list(range(len(reader))[args.frames])
            if not chosen:
                raise UsageError(f"--frames: selects no frame of the {len(reader)}")
            frames = reader[args.frames]
        if len(chosen) > 1 and not (averaged or pvd):
            raise UsageError(f"--frames: {len(chosen)} frames need --average, --time-width or "
                             f"--pvd (one field per frame)")
        if averaged or len(chosen) == 1 and pvd is None:
            field = sg.coarse_grain_frames(
                frames, args.kernel, args.width, progress=True,
                time_kernel=args.time_kernel if args.time_width is not None else None,
                time_width=args.time_width, at=args.at, **kw)
        else:
            from stressgrid.output.vtk import write_pvd

            vti_dir = pvd.with_suffix("")
            vti_dir.mkdir(parents=True, exist_ok=True)
            names = [vti_dir / f"{vti_dir.name}_{k:06d}.vti" for k in chosen]
            for name in names:
                check_target(name, args.force)
            entries = []
            bounds = kw.pop("bounds")
            with Progress(len(chosen), "frames", "cg ") as bar:
                for k, name, snap in zip(chosen, names, frames):
                    if bounds is None:
                        bounds = _bounds_of(snap, None)
                    field = sg.coarse_grain(snap, args.kernel, args.width, bounds=bounds, **kw)
                    write_cg(field, name, args.force)
                    t = snap.meta.get("time")
                    entries.append((t if t is not None else (snap.meta.get("step") or k), name))
                    bar.update()
            write_pvd(entries, pvd, overwrite=args.force)
            print(f"wrote {pvd} ({len(entries)} frames in {vti_dir}/)", file=sys.stderr)
    if out is not None:
        write_cg(field, out, args.force)
        print(f"wrote {out}", file=sys.stderr)
    if plot is not None:
        plot_cg(field, plot, quantity=args.quantity, slice_=args.slice, overwrite=args.force)
        print(f"wrote {plot}", file=sys.stderr)
    rho = field.density
    szz = field.stress[..., 2, 2]
    what = (f"{len(chosen)} frames averaged" if averaged and len(chosen) > 1 else
            f"the last of {len(chosen)} frames" if len(chosen) > 1 else f"frame {chosen[0]}")
    print(f"{field.kernel} kernel, width {field.width:.4g} m (cutoff {field.cutoff:.4g} m), "
          f"dims {field.dims}, mesh {'x'.join(map(str, field.shape))} over "
          f"{field.mesh.lo.round(6).tolist()} .. {field.mesh.hi.round(6).tolist()} m, {what}")
    print(f"density up to {rho.max():.4g} kg/m^3, solid fraction up to "
          f"{field.solid_fraction.max():.3g}; sigma_zz from {szz.min():.4g} to {szz.max():.4g} "
          f"Pa (tension positive)")


def _mpi_world():
    """MPI_COMM_WORLD when launched by mpiexec with several ranks (MPICH, Open MPI), else None
    (mpi4py is imported only then)."""
    import os

    for key in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE"):
        try:
            if int(os.environ.get(key, "1")) > 1:
                from mpi4py import MPI

                return MPI.COMM_WORLD
        except ValueError:
            pass
    return None


def cmd_info(args):
    with _open_input(args) as reader:
        n = len(reader)
        fmt = reader.format_name
        k = _frame_index(reader, args.frame) % n
        snap = reader[k]
    step = snap.meta.get("step")
    at = f"frame {k}" + (f", timestep {step}" if step is not None else "")
    print(f"format     {fmt}, {n} frame{'s' if n != 1 else ''} (showing "
          f"{'the last, ' if k == n - 1 else ''}{at})")
    lo, hi = snap.extent()
    ck = sg.self_checks(snap)
    src = dict(snap.meta).get("source", {})
    print(f"source     {src.get('format', '?')}: {', '.join(map(str, src.get('files', [])))}")
    print(f"particles  {snap.n_particles} {'spheres' if snap.is_sphere else 'ellipsoids'}, "
          f"total mass {snap.mass.sum():.6g} kg")
    print(f"contacts   {snap.n_contacts} particle-particle, {snap.n_wall_contacts} wall")
    print(f"extent     {lo.round(6).tolist()} .. {hi.round(6).tolist()} m")
    print(f"gravity    {snap.gravity.tolist()} m/s^2; periodic {snap.meta['periodic']}")
    print(f"checks     max unbalanced force {ck['max_unbalanced']:.3g} x weight, rms speed "
          f"{ck['rms_speed']:.3g} m/s, {ck['particles_without_contacts']} particles without "
          f"contacts: {'at rest' if ck['at_rest'] else 'NOT at rest'}")
    if "units_hint" in ck:
        print(f"           {ck['units_hint']}")
    if "held_by_walls" in ck:
        box = ",".join(f"{v:.6g}" for v in (*lo, *hi))
        print(f"           the bed is held by walls whose contacts are missing: "
              f"{100 * ck['held_by_walls']:.0f} % of the unbalanced force is on particles at "
              f"the faces of the packing. Give the wall contacts (--walls FILE), or infer them "
              f"from the force balance: --walls infer --box {box}")
    if src.get("walls_hint") and not snap.has_wall_contacts:
        print(f"           {src['walls_hint']}")
    if "residual" in ck:
        print(f"           force balance against the data's accelerations: residual "
              f"{ck['residual']:.3g} x weight" + ("  <- wall contacts missing?"
                                                   if ck["residual"] > 1e-2 else ""))
    if "branch_over_radii_max" in ck:
        line = (f"           branch / sum of radii at most {ck['branch_over_radii_max']:.4g} "
                f"({ck['separated_pairs']} separated pairs)")
        if "contact_point_over_radius" in ck:
            lo, hi = ck["contact_point_over_radius"]
            line += f"; contact points at {lo:.4g} to {hi:.4g} radii from the centres"
        print(line)
    if snap.meta.get("walls_inferred"):
        wi = snap.meta["walls_inferred"]
        print(f"walls      inferred: {wi['contacts']} contacts from {wi['from']}; "
              f"{wi['multi_wall']} particles on two walls")


def _vtp_parts(base, snap):
    """The VTK files of one frame: particles, contacts and (when there are any) wall contacts."""
    parts = [base, base.with_name(base.stem + "_contacts.vtp")]
    if snap is None or snap.has_wall_contacts:
        parts.append(base.with_name(base.stem + "_walls.vtp"))
    return parts


def _write_vtp(snap, parts, overwrite):
    from stressgrid.output.vtk import write_contacts, write_particles, write_wall_contacts

    write_particles(snap, parts[0], overwrite=overwrite, stress=sg.particle_stress(snap))
    write_contacts(snap, parts[1], overwrite=overwrite)
    if len(parts) > 2:
        write_wall_contacts(snap, parts[2], overwrite=overwrite)


def cmd_convert(args):
    from stressgrid.output import Progress
    from stressgrid.io import table as table_io
    from stressgrid.output import check_target
    from stressgrid.output import check_targets

    out = Path(args.output)
    suffix = out.suffix.lower()
    if args.frames is not None and suffix not in (".h5", ".hdf5", ".pvd"):
        raise UsageError("--frames: only for a series (-o FILE.h5 or FILE.pvd); --frame picks "
                         "the one frame of a .vtp or tables")
    if suffix in (".h5", ".hdf5", ".pvd"):
        _targets(args, ("-o", out, None))
    elif suffix == ".vtp":
        _targets(args, *(("-o", f, None) for f in _vtp_parts(out, None)))
    elif suffix == "":
        if out.exists() and not out.is_dir():
            raise UsageError(f"-o: {out} is a file, expected a directory for the tables")
    else:
        raise UsageError(f"-o: {out.name}: expected a .h5 file, a .pvd or .vtp file, or a "
                         f"directory (tables)")
    with _open_input(args) as reader:
        chosen = range(len(reader))
        if args.frames is not None:
            chosen = chosen[args.frames]
            if not len(chosen):
                raise UsageError(f"--frames: selects no frame of the {len(reader)}")
        if suffix in (".h5", ".hdf5"):
            with sg.FrameWriter(out, overwrite=args.force) as writer, \
                    Progress(len(chosen), "frames", "converting ") as bar:
                for k in chosen:
                    writer.append(reader[k])
                    bar.update()
            print(f"wrote {out} ({len(chosen)} frames)", file=sys.stderr)
            return
        if suffix == ".pvd":
            from stressgrid.output.vtk import write_pvd

            folder = out.with_suffix("")
            folder.mkdir(parents=True, exist_ok=True)

            def base(k):
                return folder / f"{folder.name}_{k:06d}.vtp"

            for k in chosen:            # every file checked before any is written
                for f in _vtp_parts(base(k), None):
                    check_target(f, args.force)
            entries = []
            with Progress(len(chosen), "frames", "converting ") as bar:
                for k in chosen:
                    snap = reader[k]
                    parts = _vtp_parts(base(k), snap)
                    _write_vtp(snap, parts, args.force)
                    t = next((snap.meta[key] for key in ("time", "step")
                              if snap.meta.get(key) is not None), k)
                    entries += [(t, f, part) for part, f in enumerate(parts)]
                    bar.update()
            write_pvd(entries, out, overwrite=args.force)
            print(f"wrote {out} ({len(chosen)} frames in {folder}/: particles, contacts and "
                  f"wall contacts as parts 0, 1, 2)", file=sys.stderr)
            return
        snap = reader[_frame_index(reader, args.frame)]
    if suffix == ".vtp":
        parts = _vtp_parts(out, snap)
        _write_vtp(snap, parts, args.force)
        print(f"wrote {', '.join(map(str, parts))}", file=sys.stderr)
    else:
        kind = "parquet" if args.parquet else "csv"
        names = ["particles", "contacts"] + (["walls"] if snap.has_wall_contacts else [])
        check_targets([out / f"{n}.{kind}" for n in names], args.force)
        files = table_io.write(out, snap, overwrite=args.force, kind=kind)
        print("wrote " + ", ".join(map(str, files)), file=sys.stderr)


def cmd_formats(args):
    from stressgrid.io import format_specs

    for name, spec in format_specs().items():
        how = []
        if spec.sniff is not None:
            how.append("content")
        if spec.extensions:
            how.append(" ".join(spec.extensions))
        print(f"{name:12} {spec.description}")
        print(f"{'':12} recognised by: {', '.join(how) or 'format= only'}")


# ---------------------------------------------------------------- parser
def _input_args(p):
    p.add_argument("input", nargs="+", metavar="INPUT",
                   help="particle file (or a stressgrid .h5 file); a second and third file "
                        "are the contact and wall files (the same as --contacts and --walls)")
    p.add_argument("--format", help="input format (see `stressgrid formats`)")
    p.add_argument("--contacts", help="contact file, when the format keeps contacts apart")
    p.add_argument("--walls", help="wall-contact file, or 'infer' (with --box or planes), or "
                                   "'bodies' (YADE: every body that is not a sphere is a wall)")
    p.add_argument("--normal-only", dest="normal_only", action="store_true",
                   help="read only normal contact forces (YADE VTKRecorder files, whose shear "
                        "forces lack their direction; LAMMPS pair/local without p1 p2 p3)")
    p.add_argument("--box", help="x0,y0,z0,x1,y1,z1: the container for --walls infer")
    p.add_argument("--faces", help="which box faces are walls (default xlo,xhi,ylo,yhi,zlo)")
    p.add_argument("--units", choices=("si", "cgs", "micro", "nano"),
                   help="units of the dump (LAMMPS styles si, cgs, micro, nano)")
    p.add_argument("--script", help="the engine's input script (to name c_ID[k] columns)")
    p.add_argument("--density", type=_finite_float,
                   help="particle density [kg/m^3], for formats without mass")
    p.add_argument("--mapping", help="TOML column mapping for generic tables")
    p.add_argument("--gravity", metavar="GX,GY,GZ",
                   help="gravitational acceleration [m/s^2] (default 0,0,-9.81, or what the "
                        "input script's fix gravity says)")
    p.add_argument("--keywords", metavar="'KW ...'",
                   help="LIGGGHTS: the keywords of compute pair/gran/local, in order (when no "
                        "--script names the c_ID[k] columns), e.g. 'pos id force contactPoint'")
    p.add_argument("--wall-keywords", dest="wall_keywords", metavar="'KW ...'",
                   help="LIGGGHTS: the keywords of compute wall/gran/local, in order")
    p.add_argument("--computes", metavar="ID:KW,...",
                   help="LAMMPS: the keywords of each compute pair/local whose c_ID[k] columns "
                        "the contact dump holds, e.g. 'pl:fx,fy,fz,p1,p2,p3' (';' between "
                        "computes)")
    p.add_argument("--wall-names", dest="wall_names", metavar="'NAME ...'",
                   help="MercuryDPM: a name for each wall index, in order")
    p.add_argument("--cell", metavar="LX,LY,LZ",
                   help="YADE: the periodic cell's edge lengths, when the export lacks them")
    p.add_argument("--periodic", metavar="AXES",
                   help="MercuryDPM: the periodic axes, e.g. x or x,z (default: the "
                        "PeriodicBoundary lines of the run's .restart file, if any); LAMMPS and "
                        "LIGGGHTS dumps say it themselves (pp bounds)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def build_parser():
    ap = _Parser(prog="stressgrid", description=__doc__)
    ap.add_argument("--version", action="version", version=f"stressgrid {sg.__version__}")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    ap.add_argument("--threads", type=_positive_int, metavar="N",
                    help="threads of the compiled kernels (default: NUMBA_NUM_THREADS, or every "
                         "core); results do not depend on it")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("compare-formulas", help="every formula's tensor and RAI for one region")
    _input_args(p)
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame (0 the first, -1 the last: the default)")
    p.add_argument("--region", help="x0,y0,z0,x1,y1,z1 (default: the particles' extent)")
    p.add_argument("--volume", type=_positive_volume, help="override the region volume [m^3]")
    p.add_argument("--origin", default="0,0,0", help="origin of Drescher/De Saxcé (x,y,z)")
    p.add_argument("--formulas", default="all", type=_formula_list,
                   help=f"comma-separated names or 'all' ({', '.join(sg.FORMULAS)})")
    p.add_argument("--kinematics", default="auto", choices=("auto", "data", "derived"),
                   help="accelerations from the data, derived from the forces, or auto (data when the dump has them)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--json", action="store_true", help="the report as JSON (schema in docs/cli.md)")
    g.add_argument("--csv", action="store_true", help="the report as a CSV table")
    g.add_argument("--markdown", action="store_true", help="the report as a Markdown table")
    p.add_argument("-o", "--output", help="write the report to this file instead of stdout")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("grid", help="per-cell stress field")
    _input_args(p)
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame (0 the first, -1 the last: the default)")
    p.add_argument("--shape", required=True, help="NXxNYxNZ")
    p.add_argument("--bounds", help="x0,y0,z0,x1,y1,z1 (default: the particles' extent)")
    p.add_argument("--formula", default="bagi", choices=sg.FORMULAS, help="the formula")
    p.add_argument("-o", "--output", help="out.vti, out.csv, out.parquet or out.h5")
    p.add_argument("--chunk", type=_positive_int, metavar="ROWS",
                   help="read and sum the contacts about ROWS at a time (memory: the particles "
                        "and one chunk; the field is the same). Under mpiexec the ranks split "
                        "the frame's contacts between them")
    p.set_defaults(func=cmd_grid)

    p = sub.add_parser("sweep", help="grid-resolution sweep at a probe point")
    _input_args(p)
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame (0 the first, -1 the last: the default)")
    p.add_argument("--shapes", required=True, help="e.g. 1x1x1,3x3x3,5x5x5")
    p.add_argument("--formula", default="bagi", choices=sg.FORMULAS, help="the formula")
    p.add_argument("--probe", default="center", help="'center' or x,y,z")
    p.add_argument("--bounds", help="x0,y0,z0,x1,y1,z1 (default: the particles' extent)")
    p.add_argument("-o", "--output", help="table (.csv)")
    p.add_argument("--plot", help="figure (.png)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("plot", help="a slice of one stress component")
    _input_args(p)
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame (0 the first, -1 the last: the default)")
    p.add_argument("--shape", required=True, help="NXxNYxNZ")
    p.add_argument("--bounds", help="x0,y0,z0,x1,y1,z1 (default: the particles' extent)")
    p.add_argument("--formula", default="bagi", choices=sg.FORMULAS, help="the formula")
    p.add_argument("--component", default="zz", choices=COMPONENTS,
                   help="the stress component drawn (default zz)")
    p.add_argument("--slice", default="y", type=_slice,
                   help="AXIS=VALUE, or AXIS for the middle")
    p.add_argument("--style", default="contour", choices=("contour", "zebra"),
                   help="colour map with contour lines, or grey bands")
    p.add_argument("--isosurface", type=_finite_floats, metavar="VALUE[,VALUE...]",
                   help="a 3-D view of the surface sigma_COMPONENT = VALUE (Pa) instead of a "
                        "slice, coloured by height; several values: nested surfaces, each "
                        "coloured by its stress")
    p.add_argument("-o", "--output", required=True, help="the figure (.png)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("series", help="grid stress over the frames of a run")
    _input_args(p)
    p.add_argument("--shape", required=True, help="NXxNYxNZ")
    p.add_argument("--formula", default="bagi", choices=sg.FORMULAS, help="the formula")
    p.add_argument("--bounds", default="follow",
                   help="follow (each frame's particles), fixed (the first frame's) or "
                        "x0,y0,z0,x1,y1,z1")
    p.add_argument("--every", type=_positive_int, default=1, help="use every k-th frame")
    p.add_argument("--frames", type=_frame_range, metavar="START:STOP[:STEP]",
                   help="the frames to use, as a Python slice (0:100:10, -20:, 5:); with "
                        "--every, every k-th of those")
    p.add_argument("--component", default="zz", choices=COMPONENTS,
                   help="the component of --movie and --plot (default zz)")
    p.add_argument("--slice", default="y", type=_slice, help="slice of the --movie images")
    p.add_argument("--own-scale", dest="own_scale", action="store_true",
                   help="--movie: each image its own colour scale (default: one scale, the "
                        "range over every frame, or --vmin/--vmax)")
    p.add_argument("-o", "--output", help="series table (.csv)")
    p.add_argument("--plot", help="figure of the column of cells (nx/2, ny/2, k) against time "
                                  "(else timestep, else frame) (.png)")
    p.add_argument("--movie", help="a directory for one slice image per frame")
    p.add_argument("--vmin", type=_finite_float, metavar="PA",
                   help="the colour scale's lower end for every --movie image [Pa]")
    p.add_argument("--vmax", type=_finite_float, metavar="PA",
                   help="the colour scale's upper end for every --movie image [Pa]")
    p.add_argument("--pvd", help="fields.pvd: a ParaView time series (one fields/fields_K.vti "
                                 "per frame, with the frames' times)")
    p.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                   help="frames computed by N processes of this machine (under mpiexec the "
                        "frames are spread over the ranks instead); the table is the same")
    p.set_defaults(func=cmd_series)

    p = sub.add_parser("cg", help="continuum fields by coarse-graining (density, velocity, "
                                  "stress, wall traction, fabric) on a mesh or a profile")
    _input_args(p)
    p.add_argument("--kernel", default="lucy", choices=KERNELS,
                   help="the kernel (default lucy)")
    p.add_argument("--width", type=_positive_volume, metavar="W",
                   help="lucy, heaviside: the kernel's radius; gaussian: its standard "
                        "deviation [m] (default: a particle diameter)")
    p.add_argument("--cutoff", type=_positive_volume, metavar="C",
                   help="gaussian only: where it is cut (default 3 widths) [m]")
    p.add_argument("--mesh", required=True,
                   help="points along the kept axes: N, NxM or NxMxK (cell centres of --bounds)")
    p.add_argument("--dims", default="xyz", choices=DIMS,
                   help="the axes the fields vary along; the others are averaged over the "
                        "bounds (z: a depth profile; xz: a vertical section; 0: one average)")
    p.add_argument("--bounds", help="x0,y0,z0,x1,y1,z1 (default: the domain, or the particles' "
                                    "extent)")
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame (0 the first, -1 the last: the default)")
    p.add_argument("--frames", type=_frame_range, metavar="START:STOP[:STEP]",
                   help="several frames, as a Python slice; with --average, --time-width or "
                        "--pvd")
    p.add_argument("--average", action="store_true",
                   help="one field averaged over the --frames (each frame the same weight)")
    p.add_argument("--time-width", dest="time_width", type=_positive_volume, metavar="TAU",
                   help="smooth in time with --time-kernel of this width [s] about --at")
    p.add_argument("--time-kernel", dest="time_kernel", default="lucy",
                   choices=KERNELS, help="the temporal kernel (default lucy)")
    p.add_argument("--at", type=_finite_float, metavar="T",
                   help="the time the --time-width smoothing is centred on [s]")
    p.add_argument("-o", "--output", help="out.vti (mesh points), out.csv or out.parquet (one "
                                          "row per point)")
    p.add_argument("--pvd", help="fields.pvd: one fields/fields_K.vti per frame of --frames")
    p.add_argument("--plot", help="a figure (.png): a profile along one kept axis, or a map "
                                  "(a slice of a 3-D mesh)")
    p.add_argument("--quantity", default="s_zz",
                   help="what --plot draws: density, solid_fraction, number_density, "
                        "coordination, or s_/c_/k_ plus a component (total, contact, kinetic "
                        "stress; default s_zz)")
    p.add_argument("--slice", help="--plot of a 3-D mesh: AXIS=VALUE or AXIS (the middle)")
    p.set_defaults(func=cmd_cg)

    p = sub.add_parser("info", help="what was read, and the self-checks")
    _input_args(p)
    p.add_argument("--frame", type=int, default=-1,
                   help="which frame to show (0 the first, -1 the last: the default)")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("convert", help="to stressgrid HDF5 (all frames), a ParaView series "
                                       "(.pvd), VTK (.vtp particles + _contacts.vtp + "
                                       "_walls.vtp) or tables (a directory)")
    _input_args(p)
    p.add_argument("-o", "--output", required=True,
                   help="FILE.h5 (every frame), FILE.pvd (every frame: FILE/FILE_K.vtp, "
                        "_contacts.vtp, _walls.vtp and the collection), FILE.vtp (one frame) "
                        "or a directory (tables of one frame)")
    p.add_argument("--frame", type=int, default=-1,
                   help="frame for .vtp/tables (default: last)")
    p.add_argument("--frames", type=_frame_range, metavar="START:STOP[:STEP]",
                   help="the frames of a .h5 or .pvd series, as a Python slice (default: all)")
    p.add_argument("--parquet", action="store_true", help="tables as Parquet instead of CSV")
    p.set_defaults(func=cmd_convert)

    p = sub.add_parser("formats", help="the known input formats")
    p.set_defaults(func=cmd_formats)
    return ap


def _split_inputs(args):
    """INPUT [CONTACTS [WALLS]]: extra positional files fill --contacts and --walls."""
    files = list(args.input)
    if len(files) > 3:
        raise UsageError(f"got {len(files)} input files, expected at most 3 (particles, "
                         f"contacts, walls)")
    args.input = files[0]
    for name, value in zip(("contacts", "walls"), files[1:]):
        if getattr(args, name):
            raise UsageError(f"the {name} file is given twice (as an INPUT and as --{name})")
        setattr(args, name, value)


def main(argv=None):
    ap = build_parser()
    argv = _join_number_lists(list(sys.argv[1:] if argv is None else argv))
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:        # usage errors (exit 2), --help and --version (exit 0)
        return exc.code
    try:
        if args.threads is not None:
            try:
                sg.set_threads(args.threads)
            except sg.InputError as exc:
                raise UsageError(f"--threads: {exc}") from None
        if hasattr(args, "input"):
            _split_inputs(args)
        args.func(args)
    except UsageError as exc:
        if args.debug:
            raise
        _say(f"stressgrid: error: {_one_line(exc)}")
        return 2
    except (sg.InputError, OSError) as exc:
        if args.debug:
            raise
        if isinstance(exc, BrokenPipeError):
            return _closed_pipe()
        _say(f"stressgrid: error: {_one_line(exc)}")
        return 1
    except KeyboardInterrupt:
        if args.debug:
            raise
        _say("stressgrid: interrupted; no output was written under its final name")
        return 130
    except MemoryError:
        if args.debug:
            raise
        _say("stressgrid: error: out of memory (a smaller grid, or fewer frames at once)")
        return 1
    except Exception as exc:         # a bug: one line, not a traceback, and how to see it
        if args.debug:
            raise
        _say(f"stressgrid: internal error: {type(exc).__name__}: {_one_line(exc)} (run with "
             f"--debug for the traceback, and please report it)")
        return 1
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return _closed_pipe()
    return 0


def _quiet_rank():
    """Under mpiexec every rank meets a shared error alike: rank 0 alone says it."""
    import os

    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK"):
        if os.environ.get(key, "0") not in ("", "0"):
            return True
    return False


def _say(text):
    if not _quiet_rank():
        print(text, file=sys.stderr)


def _one_line(exc):
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _closed_pipe():
    """The reader of our output went away (``stressgrid info ... | head``): stop quietly."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


def console():
    """The ``stressgrid`` command: :func:`main`, then out at once with its exit code.

    The readers parse text with pyarrow on every thread, and at interpreter exit a pool thread
    still alive can make the C++ runtime abort (``terminate called without an active
    exception``, exit -6) after the work, or the one-line error, is done: an upstream pyarrow
    shutdown race. The output streams are flushed, MPI (if started) finalised, and the process
    leaves without the interpreter's teardown. Every file is already closed: outputs are
    written inside ``atomic_output``."""
    import os

    code = main()
    code = 0 if code is None else code if isinstance(code, int) else 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, ValueError):
            pass
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized():
        mpi.Finalize()
    os._exit(code)


if __name__ == "__main__":
    console()
