"""The ``refdem`` command line: ``run``, ``check`` and ``timestep``.

Exit codes (docs/refdem.md, "Errors and exit codes"): 0 success; 1 a bad input file (case,
checkpoint), an existing output, or a failed run; 2 a command-line usage error (argparse, a bad
flag value); 130 after SIGINT and 143 after SIGTERM. Every error is one line on stderr; a
traceback only with ``--debug``.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time

from refdem import __version__
from refdem import errors
from refdem.config import load
from refdem.parallel import _SelfComm, collective, ranks_differing, world


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2)."""

    def error(self, message):
        self.exit(2, f"refdem: error: {message} (see '{self.prog} --help')\n")


def _number(expected, check):
    """An argparse type: a finite float for which ``check`` holds."""
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number, expected {expected}") \
                from None
        if not (math.isfinite(value) and check(value)):
            raise argparse.ArgumentTypeError(f"{text} is out of range, expected {expected}")
        return value
    parse.__name__ = "number"
    return parse


POSITIVE = _number("a finite number > 0", lambda v: v > 0)
POISSON = _number("a number in (-1, 0.5)", lambda v: -1 < v < 0.5)


def cmd_timestep(args, comm):
    from refdem.materials import Material, rayleigh_time

    mat = Material(args.youngs_modulus, args.poisson_ratio, args.density)
    tr = rayleigh_time(args.radius, mat)
    print(f"Rayleigh time T_R = {tr:.4g} s for radius {args.radius:g} m "
          f"(E = {mat.youngs_modulus:g} Pa, nu = {mat.poisson_ratio:g}, rho = {mat.density:g})")
    if args.dt is not None:
        ratio = args.dt / tr
        verdict = "ok" if ratio <= 0.5 else "TOO LARGE: above 0.5 T_R"
        print(f"dt = {args.dt:g} s is {ratio:.3g} T_R: {verdict}")
        return 0 if ratio <= 0.5 else 1
    print(f"largest recommended dt (0.5 T_R) = {0.5 * tr:.4g} s")
    return 0


def _load(path, comm):
    """The case, read on every rank (collective): one message if any rank cannot read it or
    reads another file than rank 0."""
    with collective(comm):
        case = load(path)
    other = ranks_differing(comm, repr(case))
    if other:
        from refdem.config import ConfigError

        raise errors.on_all_ranks(ConfigError(
            f"{path}: rank {other[0]} read another case than rank 0, expected the same file on "
            f"every rank"))
    return case


def _outputs_note(out_dir):
    from pathlib import Path

    from refdem.writers import OUTPUT_NAMES

    out = Path(out_dir)
    if not out.exists():
        return "new"
    names = {p.name for p in out.iterdir()}
    if not names:
        return "empty"
    if names <= set(OUTPUT_NAMES) | {"blocks"}:
        return "holds earlier refdem outputs: run needs --force"
    return "holds files refdem did not write: run needs --force"


def cmd_check(args, comm):
    case = _load(args.case, comm)
    from refdem.simulation import Simulation

    sim = Simulation(case, progress=False, comm=comm)
    r = case.run
    steps = r.steps if r.steps is not None else r.max_time_steps()
    ratio = r.dt / sim.rayleigh
    mem = sim.n * (8 * (3 * 8 + 4) + 6 * 24 + sim.nslot * 32) + sim.npairs * (8 * 20)
    print(f"case       {case.source}")
    placed = f"from {case.particles.source}" if case.particles.source else \
        f"{case.particles.placement} placement"
    print(f"particles  {sim.n}, radius {sim.radius.min():.4g} .. {sim.radius.max():.4g} m, "
          f"{placed}, total mass {sim.mass.sum():.4g} kg")
    print(f"container  {list(case.container.lo)} .. {list(case.container.hi)} m, walls "
          f"{', '.join(case.container.walls)}")
    print(f"time step  dt = {r.dt:g} s = {ratio:.3g} of the Rayleigh time {sim.rayleigh:.3g} s"
          + ("  <- above 0.5: too large" if ratio > 0.5 else ""))
    print(f"run        up to {steps:,} steps ({steps * r.dt:g} s simulated)"
          + (f", stopping at rest (rms speed < {r.rest_speed:g} m/s, unbalanced force < "
             f"{r.rest_force:g} x weight)" if r.until_rest else ""))
    print(f"memory     about {mem / 2**20:.1f} MiB of state; {int(sim.counts[0])} contacts now")
    bound = "at most " if r.until_rest else ""
    print(f"expected   {bound}about {steps * sim.n / 5e6:.0f} s at 5e6 particle-steps/s (one core)"
          + (", less if it comes to rest earlier" if r.until_rest else ""))
    if case.walls:
        for m in case.walls:
            what = "servo to a stress" if m.mode == "stress" else "prescribed velocity"
            table = ", ".join(f"{v:g} at t = {t:g} s" for t, v in m.table)
            unit = f" (Pa; gain {m.gain:g}, max speed {m.max_speed:g} m/s)" \
                if m.mode == "stress" else " (m/s, into the sample)"
            print(f"wall {m.name:<5} {what}: {table}{unit}")

    print(f"outputs    {case.output.dir}/ ({_outputs_note(case.output.dir)})")
    return 0 if ratio <= 0.5 else 1


def cmd_run(args, comm):
    restore = errors.install_stop_handlers()
    try:
        case = _load(args.case, comm)
        ck = None
        if args.restart:
            from refdem.checkpoint import read_on_all_ranks

            ck = read_on_all_ranks(args.restart, case, args.restart_overrides, comm)
        from refdem.simulation import Simulation
        from refdem.writers import check_outputs

        out = args.out if args.out is not None else case.output.dir
        with collective(comm):           # every target, before any work
            if comm.Get_rank() == 0:
                check_outputs(out, args.force)
        kw = dict(out_dir=out, progress=not args.quiet, overwrite=args.force, comm=comm)
        sim = Simulation.from_checkpoint(ck, case, **kw) if ck is not None else \
            Simulation(case, **kw)
        result = sim.run()
    finally:
        restore()
    state = ("at rest" if result.at_rest else "NOT at rest") if case.run.until_rest else \
        "steps done"
    if sim.rank != 0:
        return 0
    print(f"refdem: {result.steps} steps, t = {result.time:.4g} s, {state}; "
          f"{result.particle_steps_per_second:.3g} particle-steps/s; outputs in "
          f"{result.out_dir}/")
    return 0


def build_parser():
    ap = _Parser(prog="refdem", description="refdem: reference DEM engine")
    ap.add_argument("--version", action="version", version=f"refdem {__version__}")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a case file")
    p.add_argument("case")
    p.add_argument("--out", help="output directory (default: the case's [output] dir)")
    p.add_argument("--force", action="store_true",
                   help="overwrite existing outputs; write into a directory holding other files")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--restart", help="continue from a checkpoint.h5 of an earlier run")
    p.add_argument("--restart-overrides", action="store_true",
                   help="with --restart: run the checkpoint's particles with the case's "
                        "material and run settings even where they differ")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("check", help="validate a case, show dt, size and expected run length")
    p.add_argument("case")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("timestep", help="Rayleigh time step of a material and radius (docs/refdem.md)")
    p.add_argument("--radius", type=POSITIVE, required=True, help="smallest radius [m]")
    p.add_argument("--youngs-modulus", type=POSITIVE, default=4.5e10)
    p.add_argument("--poisson-ratio", type=POISSON, default=0.25)
    p.add_argument("--density", type=POSITIVE, default=2650.0)
    p.add_argument("--dt", type=POSITIVE, help="a time step to check against 0.5 T_R")
    p.set_defaults(func=cmd_timestep)
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command == "run" and args.restart_overrides and not args.restart:
        ap.error("--restart-overrides needs --restart CHECKPOINT")
    # timestep needs no MPI (and starts faster without initialising it)
    try:
        comm = world() if args.command in ("run", "check") else _SelfComm()
    except Exception as exc:       # noqa: BLE001 - an MPI library that cannot start
        if args.debug:
            raise
        print(f"refdem: error: MPI could not be initialised ({errors.one_line(exc)}), expected "
              f"a working MPI library or none", file=sys.stderr)
        return 1
    rank, size = comm.Get_rank(), comm.Get_size()
    try:
        return args.func(args, comm)
    except errors.Interrupted as exc:
        # stopped at the same step on every rank, the checkpoint written: rank 0 says so
        if rank == 0:
            print(f"refdem: {exc}", file=sys.stderr)
        return _together(comm, 128 + exc.signum)
    except SystemExit:
        raise
    except BaseException as exc:       # noqa: BLE001 - every failure ends in one line
        return _fail(exc, args, comm, rank, size)


def _together(comm, code):
    """Every rank leaves with ``code`` after rank 0 has printed its line. Under ``python -m
    mpi4py`` a non-zero exit of any rank is an MPI_Abort, which could cut rank 0's line short:
    the other ranks give the launcher a moment to forward it."""
    sys.stderr.flush()
    if comm.Get_size() > 1:
        comm.Barrier()
        if comm.Get_rank() != 0:
            time.sleep(0.3)
    return code


def _fail(exc, args, comm, rank, size):
    everywhere = errors.raised_on_all_ranks(exc) or size == 1
    if isinstance(exc, KeyboardInterrupt):
        signum = errors.stop_requested()
        code = 128 + (signum or signal.SIGINT)
        text = "refdem: interrupted" + (" again: stopped at once, without a checkpoint of this "
                                        "step" if signum else "")
    else:
        code = 1
        if args.debug and size == 1:
            raise exc
        kind = exc.kind if isinstance(exc, errors.PeerError) else type(exc).__name__
        line = str(exc) if isinstance(exc, errors.PeerError) else errors.one_line(exc)
        where = "" if everywhere else f"rank {rank} of {size}"
        if errors.is_user_error(exc):
            text = f"refdem: error: {line}" + (f" ({where})" if where else "")
        else:
            text = (f"refdem: internal error: {kind}: {line} ("
                    + (f"{where}; " if where else "") + "run with --debug for the traceback)")
    if args.debug:
        import traceback

        traceback.print_exception(exc)
    if everywhere:
        if rank == 0:
            print(text, file=sys.stderr)
        return _together(comm, code)
    # this rank alone failed: the others may be waiting for it in an exchange; end them all
    print(text, file=sys.stderr)
    sys.stderr.flush()
    time.sleep(0.3)     # let the launcher forward the line before MPI_Abort kills its pipes
    comm.Abort(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
