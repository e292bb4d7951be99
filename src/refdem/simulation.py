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
   displacement against half the skin since the last list build (several ranks: in one call
   with the ghosts' rows packed, ``open_step``);
2. several ranks: one reduction (a rebuild needed anywhere, the previous step's status), while
   the ghosts' rows go to the ranks that hold them (two ranks: in the same message);
3. a rebuild when needed (springs to slots, particles migrated, ghosts exchanged, a new list),
   else the ghosts' new positions, velocities (and orientations) from the rows received;
4. contact forces with history (Hertz–Mindlin, docs/refdem.md#the-contact-law), walls and gravity
(``force_step``);
   the last step of ``advance(n)`` records every contact;
5. half kick (several ranks, when walls and cell stand still and the cell is not periodic: 4, 5
   and the next step's 1 are one call, ``close_open_step``).

Between compiled chunks, :meth:`Simulation.run` checks rest, logs energy and progress, and writes
frames, grid stress and checkpoints (:mod:`refdem.observe`, :mod:`refdem.writers`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import stressgrid as sg

from . import checkpoint as ckpt
from . import config as cfg
from . import observe
from . import parallel as par
from . import placement
from . import writers
from .errors import RunError, on_all_ranks
from .kernels import cell as KC
from .kernels import spheres as K
from .materials import Material, pack_params, rayleigh_time
from .neighbours import PairList, TooManyCells
from .runner import Runner, RunResult
from .shapes import model_for
from .state import OWNED, ParticleState, PeriodicCell, Walls

# the work of a particle in a step, for balancing the blocks: 1 for the particle (its step and
# its pair entries) plus this much for each of its contacts (its contact law). Fitted to two
# ranks' kernel times and counts in a packing bed (docs/results/bench_deposit_mpi.txt).
CONTACT_WORK = 0.25


def _motion_of(cls, name, prescribed, value, stress, gain, limit, unit):
    """A WallMotion or CellMotion from a call's arguments: ``value`` (the prescribed speed or
    rate, in ``unit``), ``stress``, or neither (fixed)."""
    call = "set_wall_motion" if cls is cfg.WallMotion else "set_cell_motion"
    if value is not None and stress is not None:
        raise ValueError(f"{call}: {prescribed} or stress, not both")
    if value is None and stress is None:
        return cls(name, "fixed", ())
    mode, given = (prescribed, value) if value is not None else ("stress", stress)
    table = cfg.table_of("<call>", f"{call} {mode}", given, unit if mode == prescribed else "Pa")
    return cls(name, mode, table, float(gain), float(limit))


def _pick(value, default):
    return default if value is None else np.asarray(value, float)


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
                state = placement.initial_state(case)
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
            self.walls = Walls(c.lo, c.hi, cfg.WALL_NAMES,
                               c.walls + (("x-",) if c.cylinder else ()), case.walls,
                               cylinder=c.cylinder)
            self.cell = PeriodicCell(c.lo, c.hi, c.periodic, case.cell)
            if state.get("cell") is not None:       # a checkpoint's cell, deformed as it was
                self.cell.restore(state["cell"], self.walls.p)
            if self.cell.periodic:
                x = self.cell.wrap_into(x)
            self.prm = pack_params(case, radius)
            self.rayleigh = rayleigh_time(radius.min(), self.material)
            # a particle further than this outside the container has left the domain
            self.margin = 4.0 * float(radius.max())
            self.halo = 2.0 * self.r_max + self.prm[K.P_SKIN]
        pc = case.parallel
        try:        # the same layout on every rank: refused on every rank alike
            self.dom = par.Domain(self.comm, pc.blocks, *self.domain_box(), self.halo,
                                  adaptive=pc.adaptive, balance=pc.balance,
                                  rebalance_every=pc.rebalance_every,
                                  gravity=self.gravity, periodic=c.periodic)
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
            def gid_of(row):
                return state["gid"][row] if state.get("gid") is not None else row + 1

            if state.get("check", True):
                # a bed read from a file may press on the walls by its contacts' overlaps
                overlap = self.walls.first_overlap(x, radius, (semi, q) if ellipsoid else None,
                                                   state.get("tolerance", 0.0))
                if overlap is not None:
                    p, wall = overlap
                    where = "make the [container] hold the bed of particles.from" \
                        if case.particles.source else "move particles.region inside the container"
                    raise cfg.ConfigError(
                        f"{case.source}: particle {int(gid_of(p))} at {x[p].round(6).tolist()} "
                        f"starts overlapping wall {wall} ({where})")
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
        for motion in case.cell:        # a prescribed rate starts with its mean velocity field
            self.cell.set_motion(motion, 0.0, None if state.get("F") is not None else st)
        if state.get("cell") is not None:   # the rates and integrals a checkpoint had
            self.cell.arrays.rate[:], self.cell.arrays.integral[:] = state["cell"][2:4]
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
        self._new_send_buffer(0)
        self._no_rows = np.empty((0, self.model.ghost_width))
        self._rebuild(migrate=False)
        self.last_rows = None
        if state.get("F") is None:
            self._force(True)            # forces of the initial state
            self._move_walls_next()
        self.last_rows = observe.output_rows(self)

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
    # ------------------------------------------------------------------ rebuilds
    def _rebuild(self, migrate=True, rebalance=False):
        """A new pair list: history to slots, then (with several ranks) cuts moved, particles
        migrated and ghosts exchanged, and (periodic) this rank's own images added, then the
        list built and the springs read back."""
        st, d, cell = self.state, self.dom, self.cell
        self.pairs.springs_to_slots(st)
        self._check_domain()
        if d.size > 1 and migrate:
            d.update(st.x[:st.nown], st.radius[:st.nown], rebalance,
                     1.0 + CONTACT_WORK * st.hist_n[:st.nown])
            rows, slots, sc = d.migrate(st.owned_rows(), st.slot_rows(),
                                        st.hist_n[:st.nown].copy(), OWNED["x"])
            self.migrated += d.migrated
            st.set_owned_rows(rows)
            st.set_slots(slots, sc)
        elif d.size > 1 or cell.periodic:
            st.trim_to_owned()
        if d.size > 1 or cell.periodic:
            lo, hi = cell.box()
            if cell.periodic:
                short = np.flatnonzero(cell.on & (hi - lo <= 2.0 * self.halo))
                if len(short):
                    a = int(short[0])
                    raise on_all_ranks(RunError(
                        f"step {self.step}: the periodic cell has shrunk to {hi[a] - lo[a]:.4g} m "
                        f"along {'xyz'[a]}, two pair reaches ({2 * self.halo:.4g} m) or less"))
            idx = d.select_ghosts(st.x[:st.nown], lo, hi)
            self._new_send_buffer(len(idx))
            code = d.send_code if cell.periodic else None
            ghosts = d.exchange(st.ghost_rows(idx, code))
            if cell.periodic:
                ghosts = np.concatenate([ghosts, st.ghost_rows(d.image_src, d.image_code)])
            st.append_ghosts(ghosts)
            if cell.periodic:
                st.shift = np.zeros((st.nlocal, 6))
                KC.image_shifts(st.code, st.shift, st.nown, cell.arrays)
        try:
            built = self.pairs.build(st, self.walls)
        except TooManyCells as exc:
            raise cfg.ConfigError(f"{self.case.source}: {exc}") from None
        if not built:                   # cannot happen: the grid spans every particle
            raise RunError(f"step {self.step}: a particle is outside the cell grid")
        cell.arrays.travel[:] = 0.0
        self.rebuilds += 1

    def _new_send_buffer(self, n):
        """The buffer of a step's ``n`` ghosts' rows (``_send_buf``) and one row after them
        (``_send_full``: the header of a two-rank step)."""
        self._send_full = np.empty((n + 1, self.model.ghost_width))
        self._send_buf = self._send_full[:n]

    def rebuild(self):
        """A new pair list and wall masks now (the trajectory does not depend on when lists
        are built; collective)."""
        self._rebuild()

    def _forward(self, rows):
        """This step's ghosts from the ``rows`` their owners sent (positions, velocities and
        orientations: ``open_step`` packed them), and, in a periodic run, this rank's own
        images."""
        d, st, cell = self.dom, self.state, self.cell
        if rows is not None:
            self.model.receive(st, rows)
        if cell.periodic and len(d.image_src):
            first = st.nown + int(d.recv_counts.sum())
            KC.local_images(d.image_src, st.x, st.v, st.w, first)
            self.model.image_orientations(st, d.image_src, first)
        if cell.moving:
            KC.image_shifts(st.code, st.shift, st.nown, cell.arrays)

    def _check_domain(self):
        """Stop (on every rank) when an owned particle is far outside the container."""
        st = self.state
        x = st.x[:st.nown]
        out = np.flatnonzero((((x < self.walls.lo - self.margin) |
                               (x > self.walls.hi + self.margin)) & ~self.cell.on).any(axis=1))
        self._collective_status(K.LEFT_DOMAIN if len(out) else K.OK,
                                int(out[0]) if len(out) else -1)

    # ------------------------------------------------------------------ stepping
    def _force(self, record):
        self.model.force_step(self, record or self.cell.servo)
        self.cross_pair_steps += int(self.counts[K.C_CROSS])
        self._collective_status(int(self.counts[K.C_STATUS]), int(self.counts[K.C_PARTICLE]))

    def _move_walls_next(self):
        """The moving walls' speeds and the deforming cell's rates for the next step, from this
        step's wall and cell sums (every rank's, added) and the time (the compiled one-rank loop
        does the same between its steps)."""
        if self.walls.moving:
            if self.size > 1:
                self.dom.allreduce_sum(self.walls.arrays.sums)
            K.wall_speeds(self.walls.arrays, self.step * self.prm[K.P_DT], self.prm[K.P_DT])
        cell = self.cell
        if cell.moving:
            st, pl = self.state, self.pairs
            if cell.servo:
                KC.cell_sums(pl.rec, int(self.counts[K.C_PAIRS]), pl.rec_w,
                             int(self.counts[K.C_WALLS]), st.x, st.shift, st.radius, st.mass,
                             st.nown, self.prm, cell.arrays.sums)
                if self.size > 1:
                    self.dom.allreduce_sum(cell.arrays.sums)
            KC.cell_rates(cell.arrays, self.walls.p, self.step * self.prm[K.P_DT], st.x, st.v,
                          st.nown)

    def set_wall_motion(self, name, velocity=None, stress=None, gain=0.25, max_speed=0.01):
        """From the next step on, move wall ``name`` at ``velocity`` (m/s into the sample, or a
        table ``[[t, v], ...]``), or servo it to ``stress`` (Pa, compression positive, or a
        table), or hold it still (neither): a new stage of a laboratory test. Times in tables
        are the run's (``sim.time``). Collective (every rank the same call)."""
        motion = _motion_of(cfg.WallMotion, name, "velocity", velocity, stress, gain, max_speed,
                            "m/s")
        self.walls.set_motion(motion, self.time)

    def wall_rows(self) -> list:
        """One row per wall of the container: its position along its axis (a cylinder: its
        radius; m), speed into the
        sample (m/s), the force it applies to the particles (N), its area (m^2), the normal
        stress it applies (Pa, compression positive), the servo's target (Pa) and its contact
        count, at the last step (collective)."""
        wl = self.walls
        wa = wl.arrays
        sums = wa.sums.copy()
        if self.size > 1 and not wl.moving:     # a moving wall's sums are already every rank's
            self.dom.allreduce_sum(sums)
        rows = []
        t = self.step * self.prm[K.P_DT]
        for k, name in enumerate(wl.names):
            if not wl.on[k]:
                continue
            axis = k // 2
            area = wl.area(k)
            fn = float(sums[k, K.W_FN])
            target = float(K.table_value(t, wa.tt[k], wa.tv[k], wa.tn[k])) \
                if wa.mode[k] == K.SERVO else float("nan")
            rows.append({"step": self.step, "time": self.time, "wall": name,
                         "position": float(wa.rad[k] if wa.kind[k] == K.CYLINDER
                                           else wl.p[k, axis]), "speed": float(wa.speed[k]),
                         "fx": float(sums[k, 0]), "fy": float(sums[k, 1]),
                         "fz": float(sums[k, 2]), "area": area, "stress": fn / area,
                         "target": target, "contacts": int(round(sums[k, K.W_COUNT]))})
        return rows

    def domain_box(self):
        """The domain (lo, hi) now (m): the container, with the periodic cell's faces on its
        periodic axes."""
        lo, hi = self.cell.box()
        on = self.cell.on
        return np.where(on, lo, self.walls.lo), np.where(on, hi, self.walls.hi)

    def set_cell_motion(self, axis, rate=None, stress=None, gain=0.25, max_rate=1.0):
        """From the next step on, deform the periodic cell along ``axis`` at the true strain
        ``rate`` (1/s, positive: extension; or a table ``[[t, rate], ...]``), or servo it to
        the normal ``stress`` (Pa, compression positive, or a table), or hold it (neither).
        A new rate starts at once, the particles taking the mean velocity field's change.
        Collective."""
        motion = _motion_of(cfg.CellMotion, axis, "rate", rate, stress, gain, max_rate, "1/s")
        self.cell.set_motion(motion, self.time, self.state)

    def cell_rows(self) -> list:
        """One row per periodic axis: the cell's length (m), strain rate (1/s), the normal
        stress of the last step's contacts over the box (Pa, compression positive: minus the
        Bagi stress of the whole cell) and the servo's target (Pa), at the last step
        (collective)."""
        cell, st, pl = self.cell, self.state, self.pairs
        ca = cell.arrays
        sums = np.zeros_like(ca.sums)        # the servo's own sums are left as they are
        KC.cell_sums(pl.rec, int(self.counts[K.C_PAIRS]), pl.rec_w, int(self.counts[K.C_WALLS]),
                     st.x, st.shift, st.radius, st.mass, st.nown, self.prm, sums)
        self.dom.allreduce_sum(sums)
        vol = float(KC.box_volume(self.walls.p))
        t = self.step * self.prm[K.P_DT]
        rows = []
        for a in np.flatnonzero(cell.on):
            target = float(K.table_value(t, ca.tt[a], ca.tv[a], ca.tn[a])) \
                if ca.mode[a] == K.SERVO else float("nan")
            rows.append({"step": self.step, "time": self.time, "axis": "xyz"[a],
                         "length": float(ca.length[a]), "rate": float(ca.rate[a]),
                         "stress": -float(sums[a, KC.CELL_VIRIAL]) / vol, "target": target})
        return rows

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
        rb = self.dom.rebalance_every if self.dom.adaptive else 0
        pending = (K.OK, -1)
        # several ranks: the next step's rebuild flag when the last call began that step
        far = None
        still = not (self.walls.moving or self.cell.moving or self.cell.periodic)
        d = self.dom
        flag = np.zeros(2, np.int64)        # the per-step reduction's buffer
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
                    self._move_walls_next()
                else:
                    self._collective_status(int(self.counts[K.C_STATUS]),
                                            int(self.counts[K.C_PARTICLE]))
                model.kick(self, 0.5 * dt)
            else:
                t0 = time.perf_counter()
                # the cell's and walls' steps as the one-rank loop takes them (the same on
                # every rank), around the drift, and the ghosts' rows packed: one call (or the
                # end of the previous one, below)
                if far is None:
                    far = model.open_step(self, self._send_buf)
                self.step += 1
                left -= 1
                t1 = time.perf_counter()
                # one reduction per step, of the rebuild flag and the previous step's status;
                # the ghosts' rows are sent while it completes (so the ranks wait once), and
                # they are used unless the list is rebuilt. Two ranks: the exchange reaches
                # every rank, and a header row after the rows is the reduction.
                flag[0], flag[1] = (1 if far else 0), pending[0]
                if d.pairwise:
                    head = self._send_full[-1]
                    head[0], head[1] = flag[0], flag[1]
                    got = d.exchange(self._send_full, header=True)
                    flag[0] = max(flag[0], int(got[-1, 0]))
                    flag[1] = max(flag[1], int(got[-1, 1]))
                    rows = got[:-1]
                else:
                    request = d.start_allreduce_max(flag)
                    rows = d.exchange(self._send_buf) if d.graph is not None else None
                    d.finish(request)
                if flag[1] != K.OK:
                    self.step -= 1
                    self._collective_status(*pending)
                balance = rb > 0 and self.step % rb == 0
                rebuilt = bool(flag[0] or balance)
                if rebuilt:
                    self._rebuild(rebalance=balance)
                    t2 = time.perf_counter()
                    self.timing["rebuild"] += t2 - t1
                else:
                    t2 = time.perf_counter()
                    self.timing["comm"] += t2 - t1
                if left > 0 and still:
                    # this step's forces and half kick and the next step's first half, in one
                    # call (walls and cell stand still: nothing to reduce between them; no
                    # periodic images to refresh)
                    if rebuilt or rows is None:
                        rows = self._no_rows
                    far = model.close_open_step(self, rows, self._send_buf)
                else:
                    if not rebuilt:
                        self._forward(rows)
                    model.force_step(self, left == 0 or self.cell.servo)
                    self._move_walls_next()
                    far = None
                self.cross_pair_steps += int(self.counts[K.C_CROSS])
                pending = (int(self.counts[K.C_STATUS]), int(self.counts[K.C_PARTICLE]))
                self.timing["compute"] += (t1 - t0) + (time.perf_counter() - t2)
                if left == 0:
                    # a failure of the last step is raised before its kick, as on one rank
                    self._collective_status(*pending)
                if far is None:
                    model.kick(self, 0.5 * dt)
        self.time = self.step * dt

    # ------------------------------------------------------------------ measures
    def sum_over_ranks(self, values):
        buf = np.asarray(values, float).copy()
        self.dom.allreduce_sum(buf)
        return buf

    def rest_measures(self):
        """(rms speed, largest unbalanced force over weight) of the current state."""
        st = self.state
        s, worst = K.rest_sums(st.v, st.F, st.mass, st.nown, self.gravity)
        buf = np.array([worst])
        self.dom.allreduce_max(buf)
        return math.sqrt(self.sum_over_ranks([s])[0] / max(self.n, 1)), float(buf[0])

    def energies(self) -> dict:
        st = self.state
        n = st.nown
        kin = 0.5 * float(np.sum(st.mass[:n, None] * st.v[:n] ** 2))
        rot = self.model.rotational_energy(st)
        grav = -float(np.sum(st.mass[:n] * (st.x[:n] @ self.gravity)))
        kin, rot, grav, el, damp, fric = self.sum_over_ranks(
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
        """Write everything the next step depends on to HDF5, so that a run restarted with any
        number of ranks continues exactly (collective; :func:`refdem.checkpoint.save`)."""
        return ckpt.save(self, path, overwrite=overwrite)

    @classmethod
    def from_checkpoint(cls, path, case, overrides=False, **kwargs):
        """A simulation of ``case`` continued from a checkpoint written with any number of
        ranks, checked against the case first (:func:`refdem.checkpoint.resume`)."""
        return ckpt.resume(cls, path, case, overrides, **kwargs)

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
        removed = int(self.sum_over_ranks([np.count_nonzero(~keep)])[0])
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
        """Run the case (:class:`refdem.runner.Runner`: the periodic operations, rest, trim and
        settle, the final outputs). Collective."""
        return Runner(self).run()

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
