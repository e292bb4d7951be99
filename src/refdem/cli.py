"""The ``refdem`` command line: ``run``, ``check`` and ``timestep``."""

from __future__ import annotations

import argparse
import sys

from refdem import __version__
from refdem.config import ConfigError, load
from refdem.materials import Material, rayleigh_time
from refdem.parallel import world


def cmd_timestep(args):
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


def cmd_check(args):
    from refdem.simulation import Simulation

    case = load(args.case)
    sim = Simulation(case, progress=False)
    r = case.run
    steps = r.steps if r.steps is not None else r.max_time_steps()
    ratio = r.dt / sim.rayleigh
    mem = sim.n * (8 * (3 * 8 + 4) + 6 * 24 + sim.nslot * 32) + sim.npairs * (8 * 20)
    print(f"case       {case.source}")
    print(f"particles  {sim.n}, radius {sim.radius.min():.4g} .. {sim.radius.max():.4g} m, "
          f"{case.particles.placement} placement, total mass {sim.mass.sum():.4g} kg")
    print(f"container  {list(case.container.lo)} .. {list(case.container.hi)} m, walls "
          f"{', '.join(case.container.walls)}")
    print(f"time step  dt = {r.dt:g} s = {ratio:.3g} of the Rayleigh time {sim.rayleigh:.3g} s"
          + ("  <- above 0.5: too large" if ratio > 0.5 else ""))
    print(f"run        up to {steps:,} steps ({steps * r.dt:g} s simulated)"
          + (f", stopping at rest (rms speed < {r.rest_speed:g} m/s, unbalanced force < "
             f"{r.rest_force:g} x weight)" if r.until_rest else ""))
    print(f"memory     about {mem / 2**20:.1f} MiB of state; {int(sim.counts[0])} contacts now")
    print(f"expected   about {steps * sim.n / 5e6:.0f} s at 5e6 particle-steps/s (one core)")
    return 0 if ratio <= 0.5 else 1


def cmd_run(args):
    from refdem.simulation import Simulation

    case = load(args.case)
    if args.restart:
        sim = Simulation.from_checkpoint(args.restart, case, out_dir=args.out,
                                         progress=not args.quiet, overwrite=args.force)
    else:
        sim = Simulation(case, out_dir=args.out, progress=not args.quiet, overwrite=args.force)
    result = sim.run()
    state = ("at rest" if result.at_rest else "NOT at rest") if case.run.until_rest else \
        "steps done"
    if sim.rank != 0:
        return 0
    print(f"refdem: {result.steps} steps, t = {result.time:.4g} s, {state}; "
          f"{result.particle_steps_per_second:.3g} particle-steps/s; outputs in "
          f"{result.out_dir}/")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="refdem", description="refdem: reference DEM engine")
    ap.add_argument("--version", action="version", version=f"refdem {__version__}")
    ap.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run a case file")
    p.add_argument("case")
    p.add_argument("--out", help="output directory (default: the case's [output] dir)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--restart", help="continue from a checkpoint.h5 of an earlier run")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("check", help="validate a case, show dt, size and expected run length")
    p.add_argument("case")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("timestep", help="Rayleigh time step of a material and radius (SPEC §5)")
    p.add_argument("--radius", type=float, required=True, help="smallest radius [m]")
    p.add_argument("--youngs-modulus", type=float, default=4.5e10)
    p.add_argument("--poisson-ratio", type=float, default=0.25)
    p.add_argument("--density", type=float, default=2650.0)
    p.add_argument("--dt", type=float, help="a time step to check against 0.5 T_R")
    p.set_defaults(func=cmd_timestep)
    args = ap.parse_args(argv)
    comm = world()
    rank, size = comm.Get_rank(), comm.Get_size()
    try:
        return args.func(args)
    except (ConfigError, ValueError) as exc:
        # raised alike on every rank (the same case, the same files): rank 0 says it
        if args.debug:
            raise
        if rank == 0:
            print(f"refdem: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        # a RunError is raised on every rank at once (a collective status check)
        if args.debug:
            raise
        if rank == 0:
            print(f"refdem: error: {exc}", file=sys.stderr)
        return 1
    except BaseException:
        # anything else happened on this rank only: end every rank rather than hang them
        if size > 1:
            import traceback

            traceback.print_exc()
            print(f"refdem: rank {rank} of {size} failed; ending every rank", file=sys.stderr)
            sys.stderr.flush()
            comm.Abort(1)
        raise


if __name__ == "__main__":
    sys.exit(main())
