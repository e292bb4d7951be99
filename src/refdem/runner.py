"""A whole refdem run: chunks of steps between the periodic operations, then the final outputs.

:class:`Runner` drives a :class:`refdem.Simulation` (which knows how to step) through its case:
frames with their grid stress and block files every ``output.every``, a checkpoint every
``output.checkpoint_every``, the rest check and energy log every ``run.check_every`` (each a
:class:`refdem.writers.Every` trigger), until ``run.steps`` / ``run.max_time`` or rest, then the
trim and settling the case asks for, then ``final.h5``, ``energy.csv``, ``grid_stress.csv`` /
``.vti`` and ``run.txt``. A failed step still leaves the last good state; a stop signal leaves a
checkpoint to restart from.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import stressgrid as sg

from . import observe
from . import parallel as par
from . import writers
from .writers import check_outputs
from .errors import Interrupted, RunError, on_all_ranks, raised_on_all_ranks, stop_requested

__all__ = ["Runner", "RunResult"]


@dataclass
class RunResult:
    steps: int
    time: float
    at_rest: bool
    rms_speed: float
    max_unbalanced: float
    wall_seconds: float
    particle_steps_per_second: float
    out_dir: Path | None



class Runner:
    """One run of a simulation (``Runner(sim).run()``, which ``sim.run()`` calls)."""

    def __init__(self, sim):
        self.sim = sim
        self._t0 = time.perf_counter()
        self._step0 = sim.step

    def run(self) -> RunResult:
        """Run the case: chunks of steps between the periodic operations (frames with the grid
        stress and block files every ``output.every``, a checkpoint every
        ``output.checkpoint_every``, the rest check and energy log every ``run.check_every``),
        until ``run.steps`` / ``run.max_time``, or rest with ``until_rest``; then trim and settle
        if the case says so, and write the final outputs. Collective."""
        sim = self.sim
        case = sim.case
        r = case.run
        root = sim.rank == 0
        if r.dt > 0.5 * sim.rayleigh and root:
            print(f"refdem: warning: dt = {r.dt:g} s is {r.dt / sim.rayleigh:.2f} of the "
                  f"Rayleigh time {sim.rayleigh:.3g} s (above 0.5)", file=sys.stderr)
        out = sim.out_dir
        max_steps = r.steps if r.steps is not None else r.max_time_steps()
        if r.steps is not None and r.max_time is not None:
            max_steps = min(max_steps, r.max_time_steps())
        writer = None
        # rank 0 checks every target before the first step (and opens the frames file); every
        # rank learns the outcome, so every rank stops alike
        with par.collective(sim.comm):
            if root:
                check_outputs(out, sim.overwrite)
                if case.output.every > 0 and case.output.frames:
                    writer = sg.FrameWriter(out / "frames.h5", overwrite=sim.overwrite)
        log = {"energy": [], "grid": [], "walls": [], "cell": [], "cg": []}
        self._grid_step = None          # the step of the last grid rows logged
        t0 = time.perf_counter()
        self._t0, self._step0 = t0, sim.step
        last_log = t0
        at_rest = False
        rms = worst = float("nan")
        frames, checkpoints = writers.Every(case.output.every), \
            writers.Every(case.output.checkpoint_every)
        stop = 0
        frames_ok = False       # publish the frames appended (also after a RunError or a stop)
        # steps and max_time count from the start of the run, also after a restart
        phases = [("deposit", max(max_steps - sim.step, 0))]
        try:
            try:
                for phase, limit in phases:
                    begin = sim.step
                    while sim.step - begin < limit:
                        stop = self._stop_signal()
                        if stop:
                            break
                        sim.advance(min([r.check_every, limit - (sim.step - begin)] +
                                         [t.steps_to_next(sim.step)
                                          for t in (frames, checkpoints) if t.period > 0]))
                        sim.last_rows = observe.output_rows(sim)
                        if frames.due(sim.step):
                            self._write_frame(writer, log["grid"], log["cg"])
                        if checkpoints.due(sim.step):
                            sim.save_checkpoint(out / "checkpoint.h5", overwrite=True)
                        if sim.step % r.check_every == 0 or sim.step - begin >= limit:
                            rms, worst = self._log_energy(log)
                            if r.until_rest and rms < r.rest_speed and worst < r.rest_force:
                                at_rest = True
                                break
                        now = time.perf_counter()
                        if sim.progress and now - last_log > 2.0:
                            last_log = now
                            self._log(phase, t0, begin, limit, rms, worst)
                    if stop:
                        break
                    if phase == "deposit" and case.trim is not None and \
                            (at_rest or not r.until_rest):
                        removed = sim.trim(case.trim.height)
                        self._grid_step = None       # a new state at the same step
                        if sim.progress:
                            print(f"refdem: trimmed {removed} particles above z = "
                                  f"{case.trim.height:g} m", file=sys.stderr)
                        if case.trim.settle and r.until_rest:
                            at_rest = False
                            phases.append(("settle", max_steps))
            except RunError as exc:
                if not raised_on_all_ranks(exc):
                    raise
                # the state at the end of the last good chunk, with the contacts of its last step
                snap = observe.snapshot_of(sim, sim.last_rows)
                with par.collective(sim.comm):
                    if root:
                        sg.write(out / "final.h5", snap, overwrite=True)
                frames_ok = True
                raise on_all_ranks(RunError(f"{exc}; the last good state was written")) from None
            frames_ok = True
        finally:
            # local only (no collective: an error of this rank alone passes through here)
            if writer is not None:
                if frames_ok:
                    writer.close()
                else:
                    writer.abort()
        if stop:
            path = sim.save_checkpoint(out / "checkpoint.h5", overwrite=True)
            raise on_all_ranks(Interrupted(stop, sim.step, sim.time, path))
        wall = time.perf_counter() - t0
        self._final_outputs(log, at_rest, rms, worst, wall)
        steps_run = sim.step - self._step0
        return RunResult(sim.step, sim.time, bool(at_rest), float(rms), float(worst), wall,
                         sim.n * steps_run / wall if wall > 0 else 0.0, out)

    def _write_frame(self, writer, grid_log, cg_log):
        """A frame (rank 0 appends it), its grid stress rows, its coarse-grained rows (with a
        [grid] kernel) and (if asked) the block file."""
        sim = self.sim
        snap = observe.snapshot_of(sim, sim.last_rows)
        if writer is not None:
            writer.append(snap)
        grid_log.append(observe.grid_rows(sim))
        if sim.case.grid.kernel is not None:
            cg_log.append(observe.cg_rows(sim))
        self._grid_step = sim.step
        if sim.case.output.blocks:
            sim.write_blocks(sim.out_dir / "blocks" / f"blocks_{sim.step:09d}.vtu")

    def _log_energy(self, log):
        """The rest measures and energies now, appended to the energy log, the walls' rows to
        the walls' log and the periodic cell's to the cell's; (rms, worst)."""
        sim = self.sim
        rms, worst = sim.rest_measures()
        e = sim.energies()
        e.update(step=sim.step, time=sim.time, rms_speed=rms, max_unbalanced=worst)
        log["energy"].append(e)
        log["walls"].extend(sim.wall_rows())
        if sim.cell.periodic:
            log["cell"].extend(sim.cell_rows())
        return rms, worst

    def _final_outputs(self, log, at_rest, rms, worst, wall):
        """final.h5, the last checkpoint, energy.csv, grid_stress.csv/.vti and run.txt."""
        sim = self.sim
        r = sim.case.run
        out = sim.out_dir
        root = sim.rank == 0
        final = sim.snapshot()
        meta_rest = at_rest if r.until_rest else None
        with par.collective(sim.comm):
            if root:
                sg.write(out / "final.h5", final, overwrite=sim.overwrite)
        sim.save_checkpoint(out / "checkpoint.h5", overwrite=True)
        # the final state's rows too, unless its step has them already (every rank alike)
        last = self._grid_step != sim.step
        if last:
            log["grid"].append(observe.grid_rows(sim))
        cg = None
        if sim.case.grid.kernel is not None:
            cg = observe.cg_field(sim)
            if last:
                log["cg"].append(observe.cg_rows(sim, cg))
        field = sim.stress_field()
        migrated = int(sim.sum_over_ranks([sim.migrated])[0])
        cross = int(sim.sum_over_ranks([sim.cross_pair_steps])[0]) // 2
        with par.collective(sim.comm):
            if root:
                writers.write_csv(out / "energy.csv", log["energy"], sim.overwrite)
                if log["walls"]:
                    writers.write_csv(out / "walls.csv", log["walls"], sim.overwrite)
                if log["cell"]:
                    writers.write_csv(out / "cell.csv", log["cell"], sim.overwrite)
                writers.write_csv(out / "grid_stress.csv",
                                  [row for rows in log["grid"] for row in rows], sim.overwrite)
                field.to_vtk(out / "grid_stress.vti", overwrite=sim.overwrite)
                if cg is not None:
                    writers.write_csv(out / "cg.csv", [r for rows in log["cg"] for r in rows],
                                      sim.overwrite)
                    cg.to_vtk(out / "cg.vti", overwrite=sim.overwrite)
                if r.until_rest and not at_rest and sim.progress:
                    print(f"refdem: max_time reached at t = {sim.time:g} s before rest (rms "
                          f"speed {rms:.3g} m/s, largest unbalanced force {worst:.3g} x "
                          f"weight); the final state is not at rest", file=sys.stderr)
                writers.write_summary(
                    out / "run.txt", sim.overwrite, steps=sim.step, time=sim.time,
                    at_rest=meta_rest, rms_speed=rms, max_unbalanced=worst, wall_seconds=wall,
                    ranks=sim.size, blocks=" ".join(map(str, sim.dom.shape)),
                    migrated=migrated, cross_block_contact_steps=cross, rebuilds=sim.rebuilds)
        if sim.progress:
            self._log("done", self._t0, 0, sim.step, rms, worst)
            if sim.size > 1:
                print(f"refdem: {sim.size} ranks, blocks {list(sim.dom.shape)}: {migrated} "
                      f"particles migrated, {cross} contact-steps across blocks",
                      file=sys.stderr)

    def _stop_signal(self):
        """The signal (SIGINT, SIGTERM) that asked the run to stop, agreed by every rank (one
        small Allreduce): all ranks stop at the same step; 0 to go on."""
        sim = self.sim
        buf = np.array([stop_requested()], np.int64)
        sim.dom.allreduce_max(buf)
        return int(buf[0])

    def _log(self, phase, t0, begin, limit, rms, worst):
        sim = self.sim
        wall = time.perf_counter() - t0
        steps = sim.step - self._step0
        rate = steps / wall if wall > 0 else 0.0
        left = max(limit - (sim.step - begin), 0)
        eta = left / rate if rate > 0 else float("inf")
        print(f"refdem: {phase} step {sim.step} t = {sim.time:.4g} s, {rate:.3g} steps/s, "
              f"{rate * sim.n:.3g} particle-steps/s, {int(sim.counts[0])} contacts, rms speed "
              f"{rms:.3g} m/s, unbalanced {worst:.3g} x weight, ETA <= {eta:.0f} s",
              file=sys.stderr)
