"""A refdem run: the order of operations of a step and of a whole run.

A :class:`Simulation` holds its parts by name:

- ``state`` (:class:`refdem.state.ParticleState`): this rank's particles, owned then ghosts,
  and their contact history;
- ``model`` (:mod:`refdem.shapes`): spheres or ellipsoids, the kernels they step with;
- ``pairs`` (:class:`refdem.neighbours.PairList`): the pair list and contact records;
- ``walls`` (:class:`refdem.state.Walls`): the container;
- ``dom`` (:class:`refdem.parallel.Domain`): the blocks of the ranks and their exchanges;
- ``prm``: the contact law's parameters (:mod:`refdem.kernels.spheres`'s layout).

One step (velocity Verlet; compiled as ``advance_block`` on one rank):

1. half kick and drift of the owned particles (``kick_drift``), with a check of each particle's
   displacement against half the skin since the last list build;
2. several ranks: one reduction (a rebuild needed anywhere, the previous step's status);
3. a rebuild when needed (springs to slots, particles migrated, ghosts exchanged, a new list),
   else the ghosts' new positions and velocities from their owners;
4. contact forces with history (Hertz–Mindlin, docs/refdem.md#the-contact-law), walls and gravity
(``force_step``);
   the last step of ``advance(n)`` records every contact;
5. half kick.

Between compiled chunks, :meth:`Simulation.run` checks rest, logs energy and progress, and writes
frames, grid stress and checkpoints (:mod:`refdem.observe`, :mod:`refdem.writers`).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import stressgrid as sg

from . import checkpoint as ckpt
from . import config as cfg
from . import observe
from . import parallel as par
from . import placement
from . import writers
from .writers import check_outputs
from .errors import Interrupted, RunError, on_all_ranks, raised_on_all_ranks, stop_requested
from .kernels import spheres as K
from .materials import Material, effective_modulus, effective_shear_modulus, rayleigh_time
from .neighbours import PairList, TooManyCells
from .shapes import model_for
from .state import CHECKPOINT, OWNED, ParticleState, Walls


def _pick(value, default):
    return default if value is None else np.asarray(value, float)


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


def contact_params(case, radius) -> np.ndarray:
    """The contact law's parameters (``kernels.spheres``'s ``P_*`` layout) of a case whose
    smallest particle has radius ``radius.min()``."""
    m = case.material
    c = case.container
    E, nu = m.youngs_modulus, m.poisson_ratio
    Ew = c.youngs_modulus if c.youngs_modulus is not None else E
    nuw = c.poisson_ratio if c.poisson_ratio is not None else nu
    prm = np.zeros(K.NPARAM)
    prm[K.P_DT] = case.run.dt
    prm[K.P_ESTAR] = effective_modulus(E, nu, E, nu)
    prm[K.P_GSTAR] = effective_shear_modulus(E, nu, E, nu)
    prm[K.P_ESTAR_W] = effective_modulus(E, nu, Ew, nuw)
    prm[K.P_GSTAR_W] = effective_shear_modulus(E, nu, Ew, nuw)
    prm[K.P_MU] = m.friction
    prm[K.P_MU_W] = m.wall_friction if m.wall_friction is not None else m.friction
    prm[K.P_XI] = m.damping_ratio
    prm[K.P_XIT] = (m.tangential_damping_ratio if m.tangential_damping_ratio is not None
                    else m.damping_ratio)
    prm[K.P_LIMIT] = 1.0 if m.limit_force else 0.0
    prm[K.P_SKIN] = 0.2 * float(radius.min())
    prm[K.P_RT] = math.sqrt(4.0 * prm[K.P_GSTAR] / prm[K.P_ESTAR])
    prm[K.P_RT_W] = math.sqrt(4.0 * prm[K.P_GSTAR_W] / prm[K.P_ESTAR_W])
    prm[K.P_RSTAR] = m.fixed_hertz_radius or 0.0
    prm[K.P_XIR] = m.rolling_damping
    return prm


def _initial_state(case):
    """Particles of a case as its [particles] table places them (every rank alike)."""
    rng = np.random.default_rng(case.particles.seed)
    radius = placement.radii(case, rng)
    x = np.ascontiguousarray(placement.positions(case, radius, rng))
    state = {"x": x, "radius": radius}
    if case.particles.initial_speed > 0:
        state["v"] = placement.velocities(case, rng)
    if case.particles.shape == "ellipsoid":
        ba, ca = case.particles.aspect
        state["semi"] = radius[:, None] * np.array([1.0, ba, ca])
        state["q"] = placement.orientations(len(radius), rng)
    return state


class Simulation:
    """A sphere or ellipsoid simulation built from a case (see docs/refdem.md), on one rank or,
    under ``mpiexec``, on every rank of ``comm`` (each owning one block of the domain).

    Examples
    --------
    >>> import refdem
    >>> sim = refdem.Simulation.from_config("examples/small_bed.toml")
    >>> sim.n
    300
    """

    def __init__(self, case: cfg.Case, out_dir=None, progress=True, overwrite=False, state=None,
                 comm=None):
        self.case = case
        self.overwrite = overwrite
        self.out_dir = Path(out_dir if out_dir is not None else case.output.dir)
        self.comm = comm if comm is not None else par.world()
        m = case.material
        semi = q = None
        # every rank builds (or was given) every particle: a failure on one rank (memory) is
        # agreed on before the first exchange, so no rank waits for a rank that stopped
        with par.collective(self.comm):
            if state is None:
                state = _initial_state(case)
            ellipsoid = state.get("semi") is not None
            if ellipsoid:
                semi = np.asarray(state["semi"], float)
                radius = semi[:, 0].copy()
                q = np.asarray(state["q"], float) if state.get("q") is not None else \
                    np.tile([1.0, 0.0, 0.0, 0.0], (len(semi), 1))
            else:
                radius = np.asarray(state["radius"], float).copy()
            x = np.ascontiguousarray(state["x"], dtype=float).copy()
            n = len(radius)
            self.n = n
            self.model = model_for(ellipsoid)
            self.state = ParticleState(ellipsoid, m.density)
            self.gravity = np.asarray(case.run.gravity, float)
            self.material = Material(m.youngs_modulus, m.poisson_ratio, m.density, m.friction)
            self.r_max = float(radius.max())
            c = case.container
            self.walls = Walls(c.lo, c.hi, cfg.WALL_NAMES, c.walls)
            self.prm = contact_params(case, radius)
            self.rayleigh = rayleigh_time(radius.min(), self.material)
            # a particle further than this outside the container has left the domain
            self.margin = 4.0 * float(radius.max())
            self.halo = 2.0 * self.r_max + self.prm[K.P_SKIN]
        pc = case.parallel
        try:        # the same layout on every rank: refused on every rank alike
            self.dom = par.Domain(self.comm, pc.blocks, self.walls.lo, self.walls.hi, self.halo,
                                  adaptive=pc.adaptive, rebalance_every=pc.rebalance_every)
        except par.DecompositionError as exc:
            raise on_all_ranks(cfg.ConfigError(f"{case.source}: {exc}")) from None
        self.rank, self.size = self.dom.rank, self.dom.size
        self.progress = progress and self.rank == 0
        with par.collective(self.comm):
            try:
                if self.dom.adaptive:
                    self.dom._even((x - radius[:, None]).min(axis=0),
                                   (x + radius[:, None]).max(axis=0))
            except par.DecompositionError as exc:
                raise cfg.ConfigError(f"{case.source}: {exc}") from None
            if state.get("check", True):
                self._check_inside(x, radius, (semi, q) if ellipsoid else None)
        mine = self.dom.owner(x) == self.rank
        gid = np.arange(1, n + 1, dtype=np.int64) if state.get("gid") is None else \
            np.asarray(state["gid"], np.int64)
        zeros = np.zeros((n, 3))
        self.stats = np.zeros(2, np.int64)          # ellipsoids: narrow-phase calls, iterations
        st = self.state
        st.set_owned(gid[mine], radius[mine], x[mine],
                     _pick(state.get("v"), zeros)[mine], _pick(state.get("w"), zeros)[mine],
                     semi=semi[mine] if ellipsoid else None,
                     q=q[mine] if ellipsoid else None,
                     L=np.asarray(state["L"])[mine] if state.get("L") is not None else None)
        for name in ("F", "T"):
            if state.get(name) is not None:
                getattr(st, name)[:] = np.asarray(state[name])[mine]
        if state.get("whist") is not None:
            st.whist[:] = np.asarray(state["whist"])[mine]
        if state.get("slots") is not None:
            st.load_slots(state["slots"])
        self.energy = np.zeros(3)
        self.counts = np.zeros(K.NCOUNTS, np.int64)
        self.step = 0
        self.time = 0.0
        self.migrated = 0
        self.cross_pair_steps = 0
        self.rebuilds = 0
        # seconds in the per-step path of several ranks: kernels, exchanges, rebuilds
        self.timing = {"compute": 0.0, "comm": 0.0, "rebuild": 0.0}
        self.pairs = PairList(self.halo, self.prm[K.P_SKIN])
        self._send_buf = np.empty((0, 9))
        self._rebuild(migrate=False)
        self._last_rows = None
        if state.get("F") is None:
            self._force(True)            # forces of the initial state
        self._last_rows = observe.output_rows(self)

    @classmethod
    def from_state(cls, x, radius, v=None, w=None, material=None, container=None, run=None,
                   semi=None, q=None, **kwargs):
        """A simulation of given particles (positions, radii, velocities), with the case's
        [material], [container] and [run] tables given as dicts (and optionally
        ``parallel=``, a [parallel] dict). Ellipsoids: ``semi`` (n, 3) semi-axes a >= b >= c and
        ``q`` (n, 4) orientations (scalar first; default: body axes along x, y, z)."""
        x = np.asarray(x, float)
        lo = x.min(axis=0) - 1.0
        extra = {"parallel": kwargs.pop("parallel")} if "parallel" in kwargs else {}
        case = cfg.from_dict({
            "material": material, "container": container, "run": run, **extra,
            "particles": {"count": len(x), "radius": float(np.max(radius)),
                          "shape": "sphere" if semi is None else "ellipsoid",
                          "region": {"lo": lo.tolist(), "hi": (x.max(axis=0) + 1.0).tolist()}}})
        state = {"x": x, "radius": radius, "v": v, "w": w, "semi": semi, "q": q}
        return cls(case, state=state, **kwargs)

    @classmethod
    def from_config(cls, source, **kwargs):
        case = source if isinstance(source, cfg.Case) else (
            cfg.from_dict(source) if isinstance(source, dict) else cfg.load(source))
        return cls(case, **kwargs)

    # ------------------------------------------------------------------ names kept from before
    @property
    def ids(self):
        return self.state.gid[:self.state.nown]

    # ------------------------------------------------------------------ set-up
    def _check_inside(self, x, radius, ellipsoids=None):
        wl = self.walls
        rot = None
        if ellipsoids is not None:
            rot = sg.quaternion_to_matrix(ellipsoids[1])
        for k in range(6):
            if not wl.on[k]:
                continue
            gap = (x - wl.p[k]) @ wl.n[k]
            reach = radius
            if rot is not None:      # the support distance along the wall normal
                body = np.einsum("nji,j->ni", rot, wl.n[k])
                reach = np.sqrt(np.sum((ellipsoids[0] * body) ** 2, axis=1))
            if np.any(gap < reach):
                p = int(np.argmin(gap - reach))
                raise cfg.ConfigError(
                    f"{self.case.source}: particle {p + 1} at {x[p].round(6).tolist()} "
                    f"starts overlapping wall {wl.names[k]} (move particles.region inside "
                    f"the container)")

    # ------------------------------------------------------------------ rebuilds
    def _rebuild(self, migrate=True, rebalance=False):
        """A new pair list: history to slots, then (with several ranks) cuts moved, particles
        migrated and ghosts exchanged, then the list built and the springs read back."""
        st, d = self.state, self.dom
        self.pairs.springs_to_slots(st)
        self._check_domain()
        if d.size > 1:
            if migrate:
                d.update(st.x[:st.nown], st.radius[:st.nown], rebalance)
                rows, slots, sc = d.migrate(st.owned_rows(), st.slot_rows(),
                                            st.hist_n[:st.nown].copy(), OWNED["x"])
                self.migrated += d.migrated
                st.set_owned_rows(rows)
                st.set_slots(slots, sc)
            else:
                st.trim_to_owned()
            idx = d.select_ghosts(st.x[:st.nown])
            st.append_ghosts(d.exchange(st.ghost_rows(idx)))
        try:
            built = self.pairs.build(st, self.walls)
        except TooManyCells as exc:
            raise cfg.ConfigError(f"{self.case.source}: {exc}") from None
        if not built:                   # cannot happen: the grid spans every particle
            raise RunError(f"step {self.step}: a particle is outside the cell grid")
        self.rebuilds += 1

    def _forward(self):
        """This step's positions and velocities of the ghosts, from their owners."""
        d, st = self.dom, self.state
        if d.graph is None:
            return
        idx = d.send_idx
        if self._send_buf.shape[0] != len(idx):
            self._send_buf = np.empty((len(idx), 9))
        K.pack_state(idx, st.x, st.v, st.w, self._send_buf)
        K.unpack_state(d.exchange(self._send_buf), st.x, st.v, st.w, st.nown)
        self.model.forward_orientations(self, d.exchange, idx)

    def _check_domain(self):
        """Stop (on every rank) when an owned particle is far outside the container."""
        st = self.state
        x = st.x[:st.nown]
        out = np.flatnonzero(((x < self.walls.lo - self.margin) |
                              (x > self.walls.hi + self.margin)).any(axis=1))
        self._collective_status(K.LEFT_DOMAIN if len(out) else K.OK,
                                int(out[0]) if len(out) else -1)

    # ------------------------------------------------------------------ stepping
    def _force(self, record):
        self.model.force_step(self, record)
        self.cross_pair_steps += int(self.counts[K.C_CROSS])
        self._collective_status(int(self.counts[K.C_STATUS]), int(self.counts[K.C_PARTICLE]))

    def _collective_status(self, code, i):
        """Every rank learns of a failure on any rank and raises the same RunError."""
        if self.size > 1:
            flag = np.array([code], np.int64)
            self.dom.allreduce_max(flag)
            if flag[0] == K.OK:
                return
        elif code == K.OK:
            return
        mine = None
        if code != K.OK:
            st = self.state
            mine = (self.rank, code, int(st.gid[i]), st.x[i].round(6).tolist(),
                    st.v[i].round(4).tolist())
        infos = [m for m in self.comm.allgather(mine) if m is not None]
        rank, code, g, pos, vel = infos[0]
        where = f" (rank {rank} of {self.size})" if self.size > 1 else ""
        if code == K.LEFT_DOMAIN:
            msg = (f"step {self.step}: particle {g}{where} left the domain at {pos} "
                   f"(velocity {vel} m/s)")
        else:
            msg = (f"step {self.step}: the force on particle {g}{where} is not finite "
                   f"(overlap too large for dt?)")
        raise on_all_ranks(RunError(msg))

    def advance(self, nsteps: int):
        """Advance ``nsteps`` steps (the order of a step is in the module docstring); the last
        one records every contact."""
        model = self.model
        left = int(nsteps)
        dt = self.prm[K.P_DT]
        half2 = 0.25 * self.prm[K.P_SKIN] ** 2
        rb = self.dom.rebalance_every if self.dom.adaptive else 0
        pending = (K.OK, -1)
        while left > 0:
            if self.size == 1:
                done = model.advance_block(self, left)
                self.step += done
                left -= done
                if self.counts[K.C_STATUS] == K.OK:
                    continue
                # this step has drifted positions and no forces yet
                self.step += 1
                left -= 1
                if self.counts[K.C_STATUS] == K.REBUILD:
                    self._rebuild()
                    self._force(left == 0)
                else:
                    self._collective_status(int(self.counts[K.C_STATUS]),
                                            int(self.counts[K.C_PARTICLE]))
            else:
                t0 = time.perf_counter()
                far = model.kick_drift(self, 0.5 * dt, dt, half2)
                self.step += 1
                left -= 1
                t1 = time.perf_counter()
                # one reduction per step: the rebuild flag and the previous step's status
                flag = np.array([1 if far else 0, pending[0]], np.int64)
                self.dom.allreduce_max(flag)
                if flag[1] != K.OK:
                    self.step -= 1
                    self._collective_status(*pending)
                balance = rb > 0 and self.step % rb == 0
                if flag[0] or balance:
                    self._rebuild(rebalance=balance)
                    t2 = time.perf_counter()
                    self.timing["rebuild"] += t2 - t1
                else:
                    self._forward()
                    t2 = time.perf_counter()
                    self.timing["comm"] += t2 - t1
                model.force_step(self, left == 0)
                self.cross_pair_steps += int(self.counts[K.C_CROSS])
                pending = (int(self.counts[K.C_STATUS]), int(self.counts[K.C_PARTICLE]))
                self.timing["compute"] += (t1 - t0) + (time.perf_counter() - t2)
                if left == 0:
                    self._collective_status(*pending)
            model.kick(self, 0.5 * dt)
        self.time = self.step * dt

    # ------------------------------------------------------------------ measures
    def _sum(self, values):
        buf = np.asarray(values, float).copy()
        self.dom.allreduce_sum(buf)
        return buf

    def rest_measures(self):
        """(rms speed, largest unbalanced force over weight) of the current state."""
        st = self.state
        s, worst = K.rest_sums(st.v, st.F, st.mass, st.nown, self.gravity)
        buf = np.array([worst])
        self.dom.allreduce_max(buf)
        return math.sqrt(self._sum([s])[0] / max(self.n, 1)), float(buf[0])

    def energies(self) -> dict:
        st = self.state
        n = st.nown
        kin = 0.5 * float(np.sum(st.mass[:n, None] * st.v[:n] ** 2))
        rot = self.model.rotational_energy(st)
        grav = -float(np.sum(st.mass[:n] * (st.x[:n] @ self.gravity)))
        kin, rot, grav, el, damp, fric = self._sum(
            [kin, rot, grav, self.energy[K.E_ELASTIC], self.energy[K.E_DAMP],
             self.energy[K.E_FRIC]])
        return {"kinetic": kin, "rotational": rot, "elastic": el, "gravitational": grav,
                "damping": damp, "friction": fric,
                "total": kin + rot + el + grav + damp + fric}

    def snapshot(self):
        """The current state as a stressgrid Snapshot (on rank 0; None on the other ranks;
        collective): particles in id order with this step's exact accelerations, every contact
        with its contact point and force, every wall contact."""
        return observe.snapshot_of(self, observe.output_rows(self))

    def local_snapshot(self) -> sg.Snapshot:
        """This rank's owned particles and ghosts with every contact it computed."""
        return observe.local_snapshot(self)

    def grid_bounds(self):
        return observe.grid_bounds(self)

    def stress_field(self, formula=None) -> sg.StressField:
        """The [grid]'s stress now (collective; :func:`refdem.observe.stress_field`)."""
        return observe.stress_field(self, formula)

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path, overwrite=False):
        """Write everything the next step depends on (positions, velocities, this step's forces,
        every contact's spring, wall springs, energy counters) to HDF5 (collective; rank 0
        writes, through a temporary file published when complete), so that a run restarted
        with any number of ranks continues exactly as the uninterrupted one would. The case's
        [material] and particle count are recorded for ``--restart``'s checks."""
        p = Path(path)
        st = self.state
        self.pairs.springs_to_slots(st)
        n = st.nown
        rows = st.owned_rows(CHECKPOINT)
        slots = st.slot_rows()
        owner = np.repeat(st.gid[:n], st.hist_n[:n]).astype(float)
        slots = np.concatenate([owner[:, None], slots], axis=1)
        rows = self.dom.gather_rows(rows)
        slots = self.dom.gather_rows(slots)
        energy = self._sum(self.energy)
        with par.collective(self.comm):         # rank 0 writes; every rank learns how it went
            if self.rank == 0:
                rows = rows[np.argsort(rows[:, 0], kind="stable")]
                slots = slots[np.lexsort((slots[:, 1], slots[:, 0]))]
                ckpt.write(p, self.step, self.time, self.case, self.size, rows, slots, energy,
                           st.ellipsoid, overwrite=overwrite)
        return p

    @classmethod
    def from_checkpoint(cls, path, case, overrides=False, **kwargs):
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
        ck = path if isinstance(path, ckpt.Checkpoint) else \
            ckpt.read_on_all_ranks(path, case, overrides, comm)
        sim = cls(case, state=ck.state(), **kwargs)
        if sim.rank == 0:
            sim.energy[:] = ck.arrays["energy"]
        sim.step, sim.time = ck.step, ck.time
        sim._last_rows = observe.output_rows(sim)
        return sim

    def write_data_file(self, path, overwrite=False):
        """Write the particles as a LAMMPS/LIGGGHTS data file (``atom_style granular`` /
        ``sphere``: ``id type diameter density x y z``, then ``Velocities``), so a peer engine
        can start from the same state (one rank). Written through a temporary file: an existing
        file is refused (``OutputExistsError``) unless ``overwrite``."""
        return writers.write_data_file(path, self.state, self.walls.lo, self.walls.hi,
                                       self.case.material.density, self.step, self.time,
                                       overwrite=overwrite)

    def trim(self, height):
        """Remove the particles whose centre is above ``height`` (their contacts go too);
        collective. Returns how many were removed."""
        st = self.state
        self.pairs.springs_to_slots(st)
        n = st.nown
        keep = st.x[:n, 2] <= height
        removed = int(self._sum([np.count_nonzero(~keep)])[0])
        if removed == 0:
            return 0
        self.pairs.x_ref = np.ascontiguousarray(self.pairs.x_ref[:n][keep])
        st.keep_owned(keep)
        self.pairs.forget(len(st.gid))
        self.n -= removed
        self._rebuild()
        # the forces of the trimmed bed (springs carried over)
        self._force(True)
        return removed

    # ------------------------------------------------------------------ a whole run
    def run(self) -> RunResult:
        """Run the case: chunks of steps between the periodic operations (frames with the grid
        stress and block files every ``output.every``, a checkpoint every
        ``output.checkpoint_every``, the rest check and energy log every ``run.check_every``),
        until ``run.steps`` / ``run.max_time``, or rest with ``until_rest``; then trim and settle
        if the case says so, and write the final outputs. Collective."""
        case = self.case
        r = case.run
        root = self.rank == 0
        if r.dt > 0.5 * self.rayleigh and root:
            print(f"refdem: warning: dt = {r.dt:g} s is {r.dt / self.rayleigh:.2f} of the "
                  f"Rayleigh time {self.rayleigh:.3g} s (above 0.5)", file=sys.stderr)
        out = self.out_dir
        max_steps = r.steps if r.steps is not None else r.max_time_steps()
        if r.steps is not None and r.max_time is not None:
            max_steps = min(max_steps, r.max_time_steps())
        writer = None
        # rank 0 checks every target before the first step (and opens the frames file); every
        # rank learns the outcome, so every rank stops alike
        with par.collective(self.comm):
            if root:
                check_outputs(out, self.overwrite)
                if case.output.every > 0 and case.output.frames:
                    writer = sg.FrameWriter(out / "frames.h5", overwrite=self.overwrite)
        log = {"energy": [], "grid": []}
        t0 = time.perf_counter()
        self._t0, self._step0 = t0, self.step
        last_log = t0
        at_rest = False
        rms = worst = float("nan")
        frames, checkpoints = writers.Every(case.output.every), \
            writers.Every(case.output.checkpoint_every)
        stop = 0
        frames_ok = False       # publish the frames appended (also after a RunError or a stop)
        # steps and max_time count from the start of the run, also after a restart
        phases = [("deposit", max(max_steps - self.step, 0))]
        try:
            try:
                for phase, limit in phases:
                    begin = self.step
                    while self.step - begin < limit:
                        stop = self._stop_signal()
                        if stop:
                            break
                        self.advance(min([r.check_every, limit - (self.step - begin)] +
                                         [t.steps_to_next(self.step)
                                          for t in (frames, checkpoints) if t.period > 0]))
                        self._last_rows = observe.output_rows(self)
                        if frames.due(self.step):
                            self._write_frame(writer, log["grid"])
                        if checkpoints.due(self.step):
                            self.save_checkpoint(out / "checkpoint.h5", overwrite=True)
                        if self.step % r.check_every == 0 or self.step - begin >= limit:
                            rms, worst = self._log_energy(log["energy"])
                            if r.until_rest and rms < r.rest_speed and worst < r.rest_force:
                                at_rest = True
                                break
                        now = time.perf_counter()
                        if self.progress and now - last_log > 2.0:
                            last_log = now
                            self._log(phase, t0, begin, limit, rms, worst)
                    if stop:
                        break
                    if phase == "deposit" and case.trim is not None and \
                            (at_rest or not r.until_rest):
                        removed = self.trim(case.trim.height)
                        if self.progress:
                            print(f"refdem: trimmed {removed} particles above z = "
                                  f"{case.trim.height:g} m", file=sys.stderr)
                        if case.trim.settle and r.until_rest:
                            at_rest = False
                            phases.append(("settle", max_steps))
            except RunError as exc:
                if not raised_on_all_ranks(exc):
                    raise
                # the state at the end of the last good chunk, with the contacts of its last step
                snap = observe.snapshot_of(self, self._last_rows)
                with par.collective(self.comm):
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
            path = self.save_checkpoint(out / "checkpoint.h5", overwrite=True)
            raise on_all_ranks(Interrupted(stop, self.step, self.time, path))
        wall = time.perf_counter() - t0
        self._final_outputs(log, at_rest, rms, worst, wall)
        steps_run = self.step - self._step0
        return RunResult(self.step, self.time, bool(at_rest), float(rms), float(worst), wall,
                         self.n * steps_run / wall if wall > 0 else 0.0, out)

    def _write_frame(self, writer, grid_log):
        """A frame (rank 0 appends it), its grid stress rows and (if asked) the block file."""
        snap = observe.snapshot_of(self, self._last_rows)
        if writer is not None:
            writer.append(snap)
        grid_log.append(observe.grid_rows(self))
        if self.case.output.blocks:
            self.write_blocks(self.out_dir / "blocks" / f"blocks_{self.step:09d}.vtu")

    def _log_energy(self, energy_log):
        """The rest measures and energies now, appended to the energy log; (rms, worst)."""
        rms, worst = self.rest_measures()
        e = self.energies()
        e.update(step=self.step, time=self.time, rms_speed=rms, max_unbalanced=worst)
        energy_log.append(e)
        return rms, worst

    def _final_outputs(self, log, at_rest, rms, worst, wall):
        """final.h5, the last checkpoint, energy.csv, grid_stress.csv/.vti and run.txt."""
        r = self.case.run
        out = self.out_dir
        root = self.rank == 0
        final = self.snapshot()
        meta_rest = at_rest if r.until_rest else None
        with par.collective(self.comm):
            if root:
                sg.write(out / "final.h5", final, overwrite=self.overwrite)
        self.save_checkpoint(out / "checkpoint.h5", overwrite=True)
        if not log["grid"]:
            log["grid"].append(observe.grid_rows(self))
        field = self.stress_field()
        migrated = int(self._sum([self.migrated])[0])
        cross = int(self._sum([self.cross_pair_steps])[0]) // 2
        with par.collective(self.comm):
            if root:
                writers.write_csv(out / "energy.csv", log["energy"], self.overwrite)
                writers.write_csv(out / "grid_stress.csv",
                                  [row for rows in log["grid"] for row in rows], self.overwrite)
                field.to_vtk(out / "grid_stress.vti", overwrite=self.overwrite)
                if r.until_rest and not at_rest and self.progress:
                    print(f"refdem: max_time reached at t = {self.time:g} s before rest (rms "
                          f"speed {rms:.3g} m/s, largest unbalanced force {worst:.3g} x "
                          f"weight); the final state is not at rest", file=sys.stderr)
                writers.write_summary(
                    out / "run.txt", self.overwrite, steps=self.step, time=self.time,
                    at_rest=meta_rest, rms_speed=rms, max_unbalanced=worst, wall_seconds=wall,
                    ranks=self.size, blocks=" ".join(map(str, self.dom.shape)),
                    migrated=migrated, cross_block_contact_steps=cross, rebuilds=self.rebuilds)
        if self.progress:
            self._log("done", self._t0, 0, self.step, rms, worst)
            if self.size > 1:
                print(f"refdem: {self.size} ranks, blocks {list(self.dom.shape)}: {migrated} "
                      f"particles migrated, {cross} contact-steps across blocks",
                      file=sys.stderr)

    def _stop_signal(self):
        """The signal (SIGINT, SIGTERM) that asked the run to stop, agreed by every rank (one
        small Allreduce): all ranks stop at the same step; 0 to go on."""
        buf = np.array([stop_requested()], np.int64)
        self.dom.allreduce_max(buf)
        return int(buf[0])

    def write_blocks(self, path, overwrite=None):
        """The block boundaries now (VTK unstructured grid, one hexahedron per block with its
        rank and particle count; outer faces drawn at the particles' extent); collective. An
        existing file is refused unless ``overwrite`` (default: the simulation's)."""
        st = self.state
        counts = np.zeros(self.size)
        counts[self.rank] = st.nown
        self.dom.allreduce_sum(counts)
        lo, hi = self.dom.bounding_box(st.x[:st.nown], st.radius[:st.nown])
        if self.rank != 0:
            return None
        return writers.write_blocks(path, self.dom, counts, lo, hi, self.r_max,
                                    self.overwrite if overwrite is None else overwrite)

    def _log(self, phase, t0, begin, limit, rms, worst):
        wall = time.perf_counter() - t0
        steps = self.step - self._step0
        rate = steps / wall if wall > 0 else 0.0
        left = max(limit - (self.step - begin), 0)
        eta = left / rate if rate > 0 else float("inf")
        print(f"refdem: {phase} step {self.step} t = {self.time:.4g} s, {rate:.3g} steps/s, "
              f"{rate * self.n:.3g} particle-steps/s, {int(self.counts[0])} contacts, rms speed "
              f"{rms:.3g} m/s, unbalanced {worst:.3g} x weight, ETA <= {eta:.0f} s",
              file=sys.stderr)


# names kept from before the parts: ``sim.x`` is ``sim.state.x``, ``sim.box_lo`` is
# ``sim.walls.lo`` and so on (read only)
_ALIASES = {name: ("state", name) for name in (
    "gid", "radius", "mass", "inertia", "x", "v", "w", "F", "T", "whist", "semi", "q", "L", "ib",
    "M", "nown", "nslot", "hist_n", "hist_gid", "hist_s", "ellipsoid")}
_ALIASES.update(box_lo=("walls", "lo"), box_hi=("walls", "hi"), wall_names=("walls", "names"),
                npairs=("pairs", "npairs"))
def _alias(part, attr):
    return property(lambda self: getattr(getattr(self, part), attr), doc=f"``{part}.{attr}``")


for _name, (_part, _attr) in _ALIASES.items():
    setattr(Simulation, _name, _alias(_part, _attr))
del _name, _part, _attr
