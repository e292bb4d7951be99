"""A refdem run: state, the order of operations, output and the stop criteria.

Per step (velocity Verlet, ``kernels.spheres.advance``): half kick, drift, cell list, contact
forces with history (Hertz–Mindlin, SPEC §5) and gravity, half kick. Between compiled chunks the
orchestration here checks rest, logs energy and progress, and writes frames through stressgrid.
"""

from __future__ import annotations

import csv
import math
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import stressgrid as sg
from stressgrid.errors import InputError
from stressgrid.output import atomic_output, check_targets

from . import checkpoint as ckpt
from . import config as cfg
from . import parallel as par
from . import placement
from .errors import Interrupted, RunError, on_all_ranks, raised_on_all_ranks, stop_requested
from .kernels import ellipsoids as KE
from .kernels import spheres as K
from .materials import Material, effective_modulus, effective_shear_modulus, rayleigh_time

WALL_AXES = {"x-": (0, 1.0), "x+": (0, -1.0), "y-": (1, 1.0), "y+": (1, -1.0), "z-": (2, 1.0),
             "z+": (2, -1.0)}


def _pick(value, default):
    return default if value is None else np.asarray(value, float)


#: the files a run writes in its output directory (besides ``blocks/blocks_<step>.vtu``)
OUTPUT_NAMES = ("frames.h5", "final.h5", "energy.csv", "grid_stress.csv", "grid_stress.vti",
                "run.txt", "checkpoint.h5")
_BLOCK_FILE = re.compile(r"blocks_\d+\.vtu")


def check_outputs(out_dir, overwrite=False) -> list:
    """Refuse, before a run, an output directory that is a file, holds files refdem did not
    write (anything but :data:`OUTPUT_NAMES` and ``blocks/``) or, without ``overwrite``, any
    earlier output; create it. Returns the output paths. Raises stressgrid's ``InputError`` /
    ``OutputExistsError``."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: is a file, expected an output directory")
    blocks = out / "blocks"
    if blocks.exists() and not blocks.is_dir():
        raise InputError(f"{blocks}: is a file, expected the directory of block outputs")
    found = sorted(out.iterdir()) if out.is_dir() else []
    block_files = sorted(blocks.iterdir()) if blocks.is_dir() else []
    foreign = [q for q in found if q.name not in OUTPUT_NAMES + ("blocks",)] + \
        [q for q in block_files if not _BLOCK_FILE.fullmatch(q.name)]
    if foreign and not overwrite:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        raise InputError(f"{out}: holds {foreign[0].relative_to(out)}{more}, which refdem did "
                         f"not write; expected a new or empty directory, or one of refdem's "
                         f"outputs (use --force to write there anyway)")
    return check_targets([out / name for name in OUTPUT_NAMES] +
                         [q for q in block_files if _BLOCK_FILE.fullmatch(q.name)], overwrite)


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




class Simulation:
    """A sphere simulation built from a case (see docs/refdem.md), on one rank or, under
    ``mpiexec``, on every rank of ``comm`` (each owning one block of the domain).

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
            self.ellipsoid = state.get("semi") is not None
            if self.ellipsoid:
                semi = np.asarray(state["semi"], float)
                radius = semi[:, 0].copy()
                q = np.asarray(state["q"], float) if state.get("q") is not None else \
                    np.tile([1.0, 0.0, 0.0, 0.0], (len(semi), 1))
            else:
                radius = np.asarray(state["radius"], float).copy()
            x = np.ascontiguousarray(state["x"], dtype=float).copy()
            n = len(radius)
            self.n = n
            self.gravity = np.asarray(case.run.gravity, float)
            self.material = Material(m.youngs_modulus, m.poisson_ratio, m.density, m.friction)
            self.r_max = float(radius.max())
            self._walls()
            self._params(radius)
            self.halo = 2.0 * self.r_max + self.prm[K.P_SKIN]
        pc = case.parallel
        try:        # the same layout on every rank: refused on every rank alike
            self.dom = par.Domain(self.comm, pc.blocks, self.box_lo, self.box_hi, self.halo,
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
                self._check_inside(x, radius, (semi, q) if self.ellipsoid else None)
        mine = self.dom.owner(x) == self.rank
        gid = np.arange(1, n + 1, dtype=np.int64) if state.get("gid") is None else \
            np.asarray(state["gid"], np.int64)
        zeros = np.zeros((n, 3))
        self.stats = np.zeros(2, np.int64)          # ellipsoids: narrow-phase calls, iterations
        self._set_owned(gid[mine], radius[mine], x[mine],
                        _pick(state.get("v"), zeros)[mine], _pick(state.get("w"), zeros)[mine],
                        semi=semi[mine] if self.ellipsoid else None,
                        q=q[mine] if self.ellipsoid else None,
                        L=np.asarray(state["L"])[mine] if state.get("L") is not None else None)
        for name in ("F", "T"):
            if state.get(name) is not None:
                getattr(self, name)[:] = np.asarray(state[name])[mine]
        if state.get("whist") is not None:
            self.whist[:] = np.asarray(state["whist"])[mine]
        if state.get("slots") is not None:
            self._load_slots(state["slots"])
        self.energy = np.zeros(3)
        self.counts = np.zeros(K.NCOUNTS, np.int64)
        self.step = 0
        self.time = 0.0
        self.migrated = 0
        self.cross_pair_steps = 0
        self.rebuilds = 0
        # seconds in the per-step path of several ranks: kernels, exchanges, rebuilds
        self.timing = {"compute": 0.0, "comm": 0.0, "rebuild": 0.0}
        self._cap = 0
        self._send_buf = np.empty((0, 9))
        self._rebuild(migrate=False)
        self._last_rows = None
        if state.get("F") is None:
            self._force(True)            # forces of the initial state
        self._last_rows = self._output_rows()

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

    # ------------------------------------------------------------------ set-up
    @property
    def ids(self):
        return self.gid[:self.nown]

    def _walls(self):
        c = self.case.container
        lo, hi = np.asarray(c.lo, float), np.asarray(c.hi, float)
        self.walls_p = np.zeros((6, 3))
        self.walls_n = np.zeros((6, 3))
        self.walls_on = np.zeros(6, np.bool_)
        self.wall_names = list(cfg.WALL_NAMES)
        for k, name in enumerate(cfg.WALL_NAMES):
            axis, sign = WALL_AXES[name]
            self.walls_p[k] = lo if sign > 0 else hi
            self.walls_n[k, axis] = sign
            self.walls_on[k] = name in c.walls
        self.box_lo, self.box_hi = lo, hi

    def _params(self, radius):
        m = self.case.material
        c = self.case.container
        E, nu = m.youngs_modulus, m.poisson_ratio
        Ew = c.youngs_modulus if c.youngs_modulus is not None else E
        nuw = c.poisson_ratio if c.poisson_ratio is not None else nu
        prm = np.zeros(K.NPARAM)
        prm[K.P_DT] = self.case.run.dt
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
        self.prm = prm
        self.rayleigh = rayleigh_time(radius.min(), self.material)
        # a particle further than this outside the container has left the domain
        self.margin = 4.0 * float(radius.max())
        density = m.density
        self._mass_of = lambda r: density * 4.0 / 3.0 * np.pi * r ** 3

    def _check_inside(self, x, radius, ellipsoids=None):
        rot = None
        if ellipsoids is not None:
            rot = sg.quaternion_to_matrix(ellipsoids[1])
        for k in range(6):
            if not self.walls_on[k]:
                continue
            gap = (x - self.walls_p[k]) @ self.walls_n[k]
            reach = radius
            if rot is not None:      # the support distance along the wall normal
                body = np.einsum("nji,j->ni", rot, self.walls_n[k])
                reach = np.sqrt(np.sum((ellipsoids[0] * body) ** 2, axis=1))
            if np.any(gap < reach):
                p = int(np.argmin(gap - reach))
                raise cfg.ConfigError(
                    f"{self.case.source}: particle {p + 1} at {x[p].round(6).tolist()} "
                    f"starts overlapping wall {self.wall_names[k]} (move particles.region inside "
                    f"the container)")

    def _set_owned(self, gid, radius, x, v, w, whist=None, mass=None, inertia=None, semi=None,
                   q=None, L=None):
        """Make these the owned particles (no ghosts yet); history slots emptied. Ellipsoids
        also take their semi-axes, orientations and (if known) angular momenta; without ``L``
        it is computed from ``w``."""
        n = len(gid)
        self.nown = n
        self.gid = np.ascontiguousarray(gid, np.int64)
        self.radius = np.ascontiguousarray(radius, float)
        if self.ellipsoid:
            self.semi = np.ascontiguousarray(semi, float)
            self.q = np.ascontiguousarray(q, float)
            vol = self.semi.prod(axis=1)
            dens = self.case.material.density
            self.mass = dens * 4.0 / 3.0 * np.pi * vol if mass is None else \
                np.ascontiguousarray(mass)
            s2 = self.semi ** 2
            self.ib = self.mass[:, None] / 5.0 * np.stack(
                [s2[:, 1] + s2[:, 2], s2[:, 0] + s2[:, 2], s2[:, 0] + s2[:, 1]], axis=1)
            self.inertia = self.ib.mean(axis=1)
            self.M = np.zeros((n, 6))
            if L is None:
                rot = sg.quaternion_to_matrix(self.q) if n else np.zeros((0, 3, 3))
                body_w = np.einsum("nji,nj->ni", rot, np.asarray(w, float))
                L = np.einsum("nij,nj->ni", rot, self.ib * body_w)
            self.L = np.ascontiguousarray(L, float)
        else:
            self.mass = self._mass_of(self.radius) if mass is None else np.ascontiguousarray(mass)
            self.inertia = (0.4 * self.mass * self.radius ** 2 if inertia is None
                            else np.ascontiguousarray(inertia))
        self.x = np.ascontiguousarray(x, float)
        self.v = np.ascontiguousarray(v, float)
        self.w = np.ascontiguousarray(w, float)
        self.F = np.zeros((n, 3))
        self.T = np.zeros((n, 3))
        self.whist = np.zeros((n, 6, 3)) if whist is None else np.ascontiguousarray(whist)
        nslot = getattr(self, "nslot", 16)
        self.nslot = nslot
        self.hist_n = np.zeros(n, np.int64)
        self.hist_gid = np.zeros((n, nslot), np.int64)
        self.hist_s = np.zeros((n, nslot, 3))
        if self.ellipsoid and n:
            w_arr = self.w
            KE.derive(0, n, self.q, self.L, self.ib, self.semi, w_arr, self.M, True)

    def _load_slots(self, rows):
        """History rows (owner gid, partner gid, s0, s1, s2) into the owned particles' slots."""
        rows = np.asarray(rows, float)
        where = {int(g): i for i, g in enumerate(self.gid[:self.nown])}
        own = np.array([where.get(int(g), -1) for g in rows[:, 0]], np.int64) if len(rows) \
            else np.zeros(0, np.int64)
        keep = own >= 0
        own, rows = own[keep], rows[keep]
        need = int(np.bincount(own, minlength=self.nown).max()) if len(own) else 0
        if need > self.nslot:
            self._grow_slots(need)
        for i, r in zip(own, rows):
            h = self.hist_n[i]
            self.hist_gid[i, h] = int(r[1])
            self.hist_s[i, h] = r[2:5]
            self.hist_n[i] = h + 1

    def _grow_slots(self, need=None):
        nslot = max(2 * self.nslot, need or 0)
        n = len(self.hist_n)
        g = np.zeros((n, nslot), np.int64)
        s = np.zeros((n, nslot, 3))
        g[:, :self.nslot] = self.hist_gid
        s[:, :self.nslot] = self.hist_s
        self.hist_gid, self.hist_s, self.nslot = g, s, nslot

    # ------------------------------------------------------------------ rebuilds
    def _springs_to_slots(self):
        """The list's springs into the owned particles' slots (growing them when full)."""
        if self._cap == 0:
            return
        while not K.list_to_slots(self.nown, self.gid, self.row_start, self.nb_j, self.nb_s,
                                  self.hist_n, self.hist_gid, self.hist_s):
            self._grow_slots()

    def _owned_rows(self):
        """One float64 row per owned particle: gid, radius, mass, inertia, x, v, w, whist."""
        n = self.nown
        cols = [self.gid[:n, None].astype(float), self.radius[:n, None], self.mass[:n, None],
                self.inertia[:n, None], self.x[:n], self.v[:n], self.w[:n],
                self.whist[:n].reshape(n, 18)]
        if self.ellipsoid:            # columns 31.. : semi-axes, quaternion, L
            cols += [self.semi[:n], self.q[:n], self.L[:n]]
        return np.concatenate(cols, axis=1)

    def _slot_rows(self):
        """The owned particles' history rows (partner gid, spring), in particle order."""
        n = self.nown
        k = np.arange(self.nslot)[None, :] < self.hist_n[:n, None]
        return np.concatenate([self.hist_gid[:n][k][:, None].astype(float),
                               self.hist_s[:n][k]], axis=1)

    def _rebuild(self, migrate=True, rebalance=False):
        """A new pair list: history to slots, then (with several ranks) cuts moved, particles
        migrated and ghosts exchanged, then the list built and the springs read back."""
        self._springs_to_slots()
        self._check_domain()
        d = self.dom
        if d.size > 1:
            if migrate:
                d.update(self.x[:self.nown], self.radius[:self.nown], rebalance)
                rows, slots, sc = d.migrate(self._owned_rows(), self._slot_rows(),
                                            self.hist_n[:self.nown].copy())
                self.migrated += d.migrated
                ell = {"semi": rows[:, 31:34], "q": rows[:, 34:38],
                       "L": rows[:, 38:41]} if self.ellipsoid else {}
                self._set_owned(rows[:, 0].astype(np.int64), rows[:, 1], rows[:, 4:7],
                                rows[:, 7:10], rows[:, 10:13], rows[:, 13:31].reshape(-1, 6, 3),
                                rows[:, 2], rows[:, 3], **ell)
                if len(sc) and sc.max() > self.nslot:
                    self._grow_slots(int(sc.max()))
                own = np.repeat(np.arange(len(sc)), sc)
                pos = np.arange(len(own)) - np.repeat(np.cumsum(sc) - sc, sc)
                self.hist_gid[own, pos] = slots[:, 0].astype(np.int64)
                self.hist_s[own, pos] = slots[:, 1:4]
                self.hist_n[:] = sc
            else:
                self._trim_to_owned()
            idx = d.select_ghosts(self.x[:self.nown])
            cols = [self.gid[idx, None].astype(float), self.radius[idx, None],
                    self.mass[idx, None], self.inertia[idx, None], self.x[idx], self.v[idx],
                    self.w[idx]]
            if self.ellipsoid:
                cols += [self.semi[idx], self.q[idx]]
            self._append_ghosts(d.exchange(np.concatenate(cols, axis=1)))
        self._build_list()
        self.rebuilds += 1

    def _trim_to_owned(self):
        n = self.nown
        names = ("gid", "radius", "mass", "inertia", "x", "v", "w")
        if self.ellipsoid:
            names += ("semi", "q", "M")
        for name in names:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n]))

    def _append_ghosts(self, g):
        self._trim_to_owned()
        self.gid = np.concatenate([self.gid, g[:, 0].astype(np.int64)])
        self.radius = np.concatenate([self.radius, g[:, 1]])
        self.mass = np.concatenate([self.mass, g[:, 2]])
        self.inertia = np.concatenate([self.inertia, g[:, 3]])
        self.x = np.ascontiguousarray(np.concatenate([self.x, g[:, 4:7]]))
        self.v = np.ascontiguousarray(np.concatenate([self.v, g[:, 7:10]]))
        self.w = np.ascontiguousarray(np.concatenate([self.w, g[:, 10:13]]))
        if self.ellipsoid:
            self.semi = np.ascontiguousarray(np.concatenate([self.semi, g[:, 13:16]]))
            self.q = np.ascontiguousarray(np.concatenate([self.q, g[:, 16:20]]))
            self.M = np.zeros((len(self.gid), 6))
            KE.derive(0, len(self.gid), self.q, self.L, self.ib, self.semi, self.w, self.M,
                      False)

    def _forward(self):
        """This step's positions and velocities of the ghosts, from their owners."""
        d = self.dom
        if d.graph is None:
            return
        idx = d.send_idx
        if self._send_buf.shape[0] != len(idx):
            self._send_buf = np.empty((len(idx), 9))
        K.pack_state(idx, self.x, self.v, self.w, self._send_buf)
        K.unpack_state(d.exchange(self._send_buf), self.x, self.v, self.w, self.nown)
        if self.ellipsoid:
            n = self.nown
            self.q[n:] = d.exchange(np.ascontiguousarray(self.q[idx]))
            KE.derive(n, len(self.gid), self.q, self.L, self.ib, self.semi, self.w, self.M,
                      False)

    def _build_list(self):
        nloc = len(self.gid)
        nown = self.nown
        cell = self.halo
        if nloc:
            lo = self.x.min(axis=0) - 0.5 * cell
            span = self.x.max(axis=0) + 0.5 * cell - lo
        else:
            lo, span = np.zeros(3), np.full(3, cell)
        dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        inv_cell = 1.0 / np.full(3, cell)
        ncell = int(np.prod(dims))
        if ncell > 50_000_000:
            raise cfg.ConfigError(f"{self.case.source}: the particles spread over {ncell:,} "
                                  f"cells of {cell:.3g} m; the domain is too large for them")
        start = np.zeros(ncell + 1, np.int64)
        order = np.zeros(nloc, np.int64)
        cell_of = np.zeros(nloc, np.int64)
        skin = self.prm[K.P_SKIN]
        if self._cap == 0:
            self._alloc_pairs(8 * nloc + 64)
        while True:
            m = K.build_pairs(self.x, self.radius, self.gid, nown, nloc, skin, lo, inv_cell, dims,
                              start, order, cell_of, self.pa, self.pb)
            if m >= -1:
                break
            self._alloc_pairs(-2 - m + (-2 - m) // 4 + 64)
        if m == -1:                       # cannot happen: the grid spans every particle
            raise RunError(f"step {self.step}: a particle is outside the cell grid")
        self.npairs = m
        self.row_start = np.zeros(nloc + 1, np.int64)
        self.nb_j = self._nb_j[:m]
        self.nb_s = self._nb_s[:m]
        K.pair_rows(self.pa, self.pb, m, nloc, self.row_start, self.nb_j, self.gid)
        self.proc = np.argsort(self.gid, kind="stable")
        K.slots_to_list(nown, self.gid, self.row_start, self.nb_j, self.nb_s, self.hist_n,
                        self.hist_gid, self.hist_s)
        if len(self.F) != nloc:                 # ghosts accumulate too (then ignored)
            F, T = np.zeros((nloc, 3)), np.zeros((nloc, 3))
            n = min(nown, len(self.F))
            F[:n], T[:n] = self.F[:n], self.T[:n]
            self.F, self.T = F, T
        self.near = np.zeros(nown, np.int64)
        K.wall_masks(self.x, self.radius, nown, skin, self.walls_p, self.walls_n, self.walls_on,
                     self.near)
        self.x_ref = self.x[:nown].copy()
        if len(self.rec_w_i) < 6 * nown:
            self._alloc_wall_records(6 * nown + 64)

    def _alloc_pairs(self, cap):
        self._cap = cap
        self.pa = np.zeros(cap, np.int64)
        self.pb = np.zeros(cap, np.int64)
        self._nb_j = np.zeros(cap, np.int64)
        self._nb_s = np.zeros((cap, 3))
        self.rec_a = np.zeros(cap, np.int64)
        self.rec_b = np.zeros(cap, np.int64)
        self.rec_c = np.zeros((cap, 3))
        self.rec_f = np.zeros((cap, 3))
        if not hasattr(self, "rec_w_i"):
            self._alloc_wall_records(6 * self.nown + 64)

    def _alloc_wall_records(self, cap):
        self.rec_w_i = np.zeros(cap, np.int64)
        self.rec_w_k = np.zeros(cap, np.int64)
        self.rec_w_c = np.zeros((cap, 3))
        self.rec_w_f = np.zeros((cap, 3))

    def _check_domain(self):
        """Stop (on every rank) when an owned particle is far outside the container."""
        n = self.nown
        x = self.x[:n]
        out = np.flatnonzero(((x < self.box_lo - self.margin) |
                              (x > self.box_hi + self.margin)).any(axis=1))
        self._collective_status(K.LEFT_DOMAIN if len(out) else K.OK,
                                int(out[0]) if len(out) else -1)

    # ------------------------------------------------------------------ stepping
    def _force_args(self, record):
        return (self.x, self.v, self.w, self.radius, self.mass, self.gravity, self.nown,
                self.proc, self.row_start, self.nb_j, self.nb_s, self.near, self.whist,
                self.walls_p, self.walls_n, self.F, self.T, self.prm, self.energy, record,
                self.rec_a,
                self.rec_b, self.rec_c, self.rec_f, self.rec_w_i, self.rec_w_k, self.rec_w_c,
                self.rec_w_f, self.counts)

    def _ell_force_args(self, record):
        return (self.x, self.v, self.w, self.M, self.semi, self.radius, self.mass, self.inertia,
                self.gravity, self.nown, self.proc, self.row_start, self.nb_j, self.nb_s, self.near,
                self.whist, self.walls_p, self.walls_n, self.F, self.T, self.prm, self.energy,
                record, self.rec_a, self.rec_b, self.rec_c, self.rec_f, self.rec_w_i,
                self.rec_w_k, self.rec_w_c, self.rec_w_f, self.counts, self.stats)

    def _force_step(self, record):
        if self.ellipsoid:
            KE.force_step(*self._ell_force_args(record))
        else:
            K.force_step(*self._force_args(record))

    def _kick(self, h):
        if self.ellipsoid:
            KE.kick(self.v, self.L, self.w, self.F, self.T, self.mass, self.q, self.ib,
                    self.semi, self.M, self.nown, h)
        else:
            K.kick(self.v, self.w, self.F, self.T, self.mass, self.inertia, self.nown, h)

    def _kick_drift(self, h, dt, half2):
        if self.ellipsoid:
            return KE.kick_drift(self.x, self.v, self.L, self.w, self.F, self.T, self.mass,
                                 self.q, self.ib, self.semi, self.M, self.nown, h, dt,
                                 self.x_ref, half2)
        return K.kick_drift(self.x, self.v, self.w, self.F, self.T, self.mass, self.inertia,
                            self.nown, h, dt, self.x_ref, half2)

    def _advance_block(self, left):
        if self.ellipsoid:
            return KE.advance_block(
                left, self.x, self.v, self.w, self.L, self.q, self.ib, self.M, self.semi,
                self.radius, self.mass, self.inertia, self.gravity, self.nown, self.proc, self.row_start,
                self.nb_j, self.nb_s, self.near, self.whist, self.walls_p, self.walls_n, self.F,
                self.T, self.x_ref, self.prm, self.energy, self.rec_a, self.rec_b, self.rec_c,
                self.rec_f, self.rec_w_i, self.rec_w_k, self.rec_w_c, self.rec_w_f,
                self.counts, self.stats, True)
        return K.advance_block(
            left, self.x, self.v, self.w, self.radius, self.mass, self.inertia,
            self.gravity, self.nown, self.proc, self.row_start, self.nb_j, self.nb_s,
            self.near, self.whist, self.walls_p, self.walls_n, self.F, self.T,
            self.x_ref, self.prm, self.energy, self.rec_a, self.rec_b, self.rec_c, self.rec_f,
            self.rec_w_i, self.rec_w_k, self.rec_w_c, self.rec_w_f, self.counts, True)

    def _force(self, record):
        self._force_step(record)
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
            mine = (self.rank, code, int(self.gid[i]), self.x[i].round(6).tolist(),
                    self.v[i].round(4).tolist())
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
        """Advance ``nsteps`` steps; the last one records every contact."""
        left = int(nsteps)
        dt = self.prm[K.P_DT]
        half2 = 0.25 * self.prm[K.P_SKIN] ** 2
        rb = self.dom.rebalance_every if self.dom.adaptive else 0
        pending = (K.OK, -1)
        while left > 0:
            if self.size == 1:
                done = self._advance_block(left)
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
                far = self._kick_drift(0.5 * dt, dt, half2)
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
                self._force_step(left == 0)
                self.cross_pair_steps += int(self.counts[K.C_CROSS])
                pending = (int(self.counts[K.C_STATUS]), int(self.counts[K.C_PARTICLE]))
                self.timing["compute"] += (t1 - t0) + (time.perf_counter() - t2)
                if left == 0:
                    self._collective_status(*pending)
            self._kick(0.5 * dt)
        self.time = self.step * dt

    # ------------------------------------------------------------------ measures
    def _sum(self, values):
        buf = np.asarray(values, float).copy()
        self.dom.allreduce_sum(buf)
        return buf

    def rest_measures(self):
        """(rms speed, largest unbalanced force over weight) of the current state."""
        s, worst = K.rest_sums(self.v, self.F, self.mass, self.nown, self.gravity)
        buf = np.array([worst])
        self.dom.allreduce_max(buf)
        return math.sqrt(self._sum([s])[0] / max(self.n, 1)), float(buf[0])

    def energies(self) -> dict:
        n = self.nown
        kin = 0.5 * float(np.sum(self.mass[:n, None] * self.v[:n] ** 2))
        rot = 0.5 * float(np.sum(self.L[:n] * self.w[:n])) if self.ellipsoid else \
            0.5 * float(np.sum(self.inertia[:n, None] * self.w[:n] ** 2))
        grav = -float(np.sum(self.mass[:n] * (self.x[:n] @ self.gravity)))
        kin, rot, grav, el, damp, fric = self._sum(
            [kin, rot, grav, self.energy[K.E_ELASTIC], self.energy[K.E_DAMP],
             self.energy[K.E_FRIC]])
        return {"kinetic": kin, "rotational": rot, "elastic": el, "gravitational": grav,
                "damping": damp, "friction": fric,
                "total": kin + rot + el + grav + damp + fric}

    def _output_rows(self):
        """This rank's part of the output (its owned particles, the contacts whose lower-gid
        particle it owns, its wall contacts), as float64 rows."""
        n = self.nown
        a = self.F[:n] / self.mass[:n, None]
        dw = self._angular_acceleration()
        cols = [self.gid[:n, None].astype(float), self.x[:n], self.v[:n], self.w[:n], a, dw,
                self.mass[:n, None], self.radius[:n, None]]
        if self.ellipsoid:
            cols += [self.semi[:n], self.q[:n]]
        prow = np.concatenate(cols, axis=1)
        npair, nwall = int(self.counts[K.C_PAIRS]), int(self.counts[K.C_WALLS])
        ra, rb = self.rec_a[:npair], self.rec_b[:npair]
        keep = ra < n
        crow = np.concatenate([self.gid[ra[keep], None].astype(float),
                               self.gid[rb[keep], None].astype(float),
                               self.rec_c[:npair][keep], self.rec_f[:npair][keep]], axis=1)
        wi = self.rec_w_i[:nwall]
        wrow = np.concatenate([self.gid[wi, None].astype(float),
                               self.rec_w_k[:nwall, None].astype(float),
                               self.rec_w_c[:nwall], self.rec_w_f[:nwall]], axis=1)
        return prow, crow, wrow

    def _angular_acceleration(self):
        """dw/dt of the owned particles: T/I for spheres; for ellipsoids Euler's equations,
        R I⁻¹ Rᵀ (T - w x L) in the global frame."""
        n = self.nown
        if not self.ellipsoid:
            return self.T[:n] / self.inertia[:n, None]
        rot = sg.quaternion_to_matrix(self.q[:n]) if n else np.zeros((0, 3, 3))
        rhs = self.T[:n] - np.cross(self.w[:n], self.L[:n])
        body = np.einsum("nji,nj->ni", rot, rhs) / self.ib[:n]
        return np.einsum("nij,nj->ni", rot, body)

    def _snapshot_of(self, rows):
        prow, crow, wrow = (self.dom.gather_rows(r) for r in rows)
        if self.rank != 0:
            return None
        prow = prow[np.argsort(prow[:, 0], kind="stable")]
        crow = crow[np.lexsort((crow[:, 1], crow[:, 0]))]
        wrow = wrow[np.lexsort((wrow[:, 1], wrow[:, 0]))]
        p = {"id": prow[:, 0].astype(np.int64)}
        names = ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "ax", "ay", "az", "dwx",
                 "dwy", "dwz", "mass", "radius")
        if self.ellipsoid:
            names = names + ("a", "b", "c", "q0", "q1", "q2", "q3")
            prow[:, 21:25] /= np.linalg.norm(prow[:, 21:25], axis=1)[:, None]
        for k, name in enumerate(names):
            p[name] = prow[:, 1 + k]
        if self.ellipsoid:
            del p["radius"]                 # the semi-axes say it
        contacts = {"i": crow[:, 0].astype(np.int64), "j": crow[:, 1].astype(np.int64)}
        walls = {"i": wrow[:, 0].astype(np.int64),
                 "wall": np.array(self.wall_names, dtype=object)[wrow[:, 1].astype(np.int64)]}
        for k, name in enumerate(("cx", "cy", "cz", "fx", "fy", "fz")):
            contacts[name] = crow[:, 2 + k]
            walls[name] = wrow[:, 2 + k]
        return sg.Snapshot(p, contacts, walls, gravity=self.gravity, time=self.time,
                           step=self.step, walls=True, domain=(self.box_lo, self.box_hi),
                           source={"format": "refdem", "case": self.case.source})

    def snapshot(self):
        """The current state as a stressgrid Snapshot (on rank 0; None on the other ranks;
        collective): particles in id order with this step's exact accelerations, every contact
        with its contact point and force, every wall contact."""
        return self._snapshot_of(self._output_rows())

    def local_snapshot(self) -> sg.Snapshot:
        """This rank's owned particles and ghosts with every contact it computed (for
        ``stressgrid.partial_sums(..., owned=...)``); the ghosts' accelerations are zero."""
        nloc, n = len(self.gid), self.nown
        acc = np.zeros((nloc, 3))
        dw = np.zeros((nloc, 3))
        acc[:n] = self.F[:n] / self.mass[:n, None]
        dw[:n] = self._angular_acceleration()
        p = {"id": self.gid, "mass": self.mass}
        if self.ellipsoid:
            for k, c in enumerate("abc"):
                p[c] = self.semi[:, k]
            q = self.q / np.linalg.norm(self.q, axis=1)[:, None]
            for k in range(4):
                p[f"q{k}"] = q[:, k]
        else:
            p["radius"] = self.radius
        for a, c in enumerate("xyz"):
            p[c] = self.x[:, a]
            p["v" + c] = self.v[:, a]
            p["w" + c] = self.w[:, a]
            p["a" + c] = acc[:, a]
            p["dw" + c] = dw[:, a]
        npair, nwall = int(self.counts[K.C_PAIRS]), int(self.counts[K.C_WALLS])
        ra, rb = self.rec_a[:npair], self.rec_b[:npair]
        contacts = {"i": self.gid[ra], "j": self.gid[rb]}
        wi = self.rec_w_i[:nwall]
        walls = {"i": self.gid[wi],
                 "wall": np.array(self.wall_names, dtype=object)[self.rec_w_k[:nwall]]}
        for a, c in enumerate("xyz"):
            contacts["c" + c] = self.rec_c[:npair, a]
            contacts["f" + c] = self.rec_f[:npair, a]
            walls["c" + c] = self.rec_w_c[:nwall, a]
            walls["f" + c] = self.rec_w_f[:nwall, a]
        return sg.Snapshot(p, contacts, walls, gravity=self.gravity, time=self.time,
                           step=self.step, walls=True, domain=(self.box_lo, self.box_hi))

    def grid_bounds(self):
        """The [grid]'s bounds: the container, or the particles' current extent (collective)."""
        if self.case.grid.bounds == "container":
            return self.box_lo.copy(), self.box_hi.copy()
        n = self.nown
        return self.dom.bounding_box(self.x[:n], self.radius[:n])

    def stress_field(self, formula=None) -> sg.StressField:
        """The [grid]'s stress now, every rank summing its own particles (its ghosts' and walls'
        contacts as external) and one Allreduce adding them (collective)."""
        g = self.case.grid
        formula = formula or g.formula
        lo, hi = self.grid_bounds()
        grid = sg.Grid(lo, hi, g.shape)
        snap = self.local_snapshot()
        owned = np.zeros(len(self.gid), np.bool_)
        owned[:self.nown] = True
        ps = sg.partial_sums(snap, grid, formulas=[formula], owned=owned)
        self.dom.allreduce_sum(ps.buffer)
        return sg.StressField(ps, formula)

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path, overwrite=False):
        """Write everything the next step depends on (positions, velocities, this step's forces,
        every contact's spring, wall springs, energy counters) to HDF5 (collective; rank 0
        writes, through a temporary file published when complete), so that a run restarted
        with any number of ranks continues exactly as the uninterrupted one would. The case's
        [material] and particle count are recorded for ``--restart``'s checks."""
        p = Path(path)
        self._springs_to_slots()
        n = self.nown
        rows = np.concatenate([self._owned_rows()[:, :31], self.F[:n], self.T[:n]] +
                              ([self.semi[:n], self.q[:n], self.L[:n]] if self.ellipsoid
                               else []), axis=1)
        slots = self._slot_rows()
        owner = np.repeat(self.gid[:n], self.hist_n[:n]).astype(float)
        slots = np.concatenate([owner[:, None], slots], axis=1)
        rows = self.dom.gather_rows(rows)
        slots = self.dom.gather_rows(slots)
        energy = self._sum(self.energy)
        with par.collective(self.comm):         # rank 0 writes; every rank learns how it went
            if self.rank == 0:
                rows = rows[np.argsort(rows[:, 0], kind="stable")]
                slots = slots[np.lexsort((slots[:, 1], slots[:, 0]))]
                ckpt.write(p, self.step, self.time, self.case, self.size, rows, slots, energy,
                           self.ellipsoid, overwrite=overwrite)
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
        sim._last_rows = sim._output_rows()
        return sim

    def write_data_file(self, path, overwrite=False):
        """Write the particles as a LAMMPS/LIGGGHTS data file (``atom_style granular`` /
        ``sphere``: ``id type diameter density x y z``, then ``Velocities``), so a peer engine
        can start from the same state (one rank). Written through a temporary file: an existing
        file is refused (``OutputExistsError``) unless ``overwrite``."""
        p = Path(path)
        lo, hi = self.box_lo, self.box_hi
        density = self.case.material.density
        n = self.nown
        lines = [f"refdem state at step {self.step} (t = {self.time:.9g} s)", "",
                 f"{n} atoms", "1 atom types", "",
                 f"{lo[0]:.17g} {hi[0]:.17g} xlo xhi", f"{lo[1]:.17g} {hi[1]:.17g} ylo yhi",
                 f"{lo[2]:.17g} {hi[2]:.17g} zlo zhi", "", "Atoms", ""]
        for k in range(n):
            x = self.x[k]
            lines.append(f"{self.gid[k]} 1 {2 * self.radius[k]:.17g} {density:.17g} "
                         f"{x[0]:.17g} {x[1]:.17g} {x[2]:.17g}")
        lines += ["", "Velocities", ""]
        for k in range(n):
            v, w = self.v[k], self.w[k]
            lines.append(f"{self.gid[k]} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} "
                         f"{w[0]:.17g} {w[1]:.17g} {w[2]:.17g}")
        with atomic_output(p, overwrite) as tmp:
            tmp.write_text("\n".join(lines) + "\n")
        return p

    def trim(self, height):
        """Remove the particles whose centre is above ``height`` (their contacts go too);
        collective. Returns how many were removed."""
        self._springs_to_slots()
        n = self.nown
        keep = self.x[:n, 2] <= height
        removed = int(self._sum([np.count_nonzero(~keep)])[0])
        if removed == 0:
            return 0
        self._keep_owned(keep)
        self.n -= removed
        self._rebuild()
        # the forces of the trimmed bed (springs carried over)
        self._force(True)
        return removed

    def _keep_owned(self, keep):
        n = self.nown
        for name in ("gid", "radius", "mass", "inertia"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n][keep]))
        for name in ("x", "v", "w", "F", "T", "x_ref"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n][keep]))
        extra = ("semi", "q", "L", "ib", "M") if self.ellipsoid else ()
        for name in ("whist", "hist_n", "hist_gid", "hist_s") + extra:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:n][keep]))
        self.nown = int(keep.sum())
        self._forget_list()

    def _forget_list(self):
        """Forget the pair list (its indices refer to removed particles)."""
        self.row_start = np.zeros(len(self.gid) + 1, np.int64)
        self.nb_j = self._nb_j[:0]
        self.nb_s = self._nb_s[:0]

    # ------------------------------------------------------------------ a whole run
    def run(self) -> RunResult:
        case = self.case
        r = case.run
        dt = r.dt
        root = self.rank == 0
        if dt > 0.5 * self.rayleigh and root:
            print(f"refdem: warning: dt = {dt:g} s is {dt / self.rayleigh:.2f} of the Rayleigh "
                  f"time {self.rayleigh:.3g} s (above 0.5)", file=sys.stderr)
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
        energy_rows, grid_rows = [], []
        t0 = time.perf_counter()
        self._t0, self._step0 = t0, self.step
        last_log = t0
        at_rest = False
        rms = worst = float("nan")
        ck = case.output.checkpoint_every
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
                        chunk = r.check_every
                        for every in (case.output.every, ck):
                            if every > 0:
                                chunk = min(chunk, every - (self.step % every))
                        chunk = min(chunk, limit - (self.step - begin))
                        self.advance(chunk)
                        self._last_rows = self._output_rows()
                        if case.output.every > 0 and self.step % case.output.every == 0:
                            snap = self._snapshot_of(self._last_rows)
                            if writer is not None:
                                writer.append(snap)
                            grid_rows.append(self._grid_rows())
                            if case.output.blocks:
                                self.write_blocks(out / "blocks" / f"blocks_{self.step:09d}.vtu")
                        if ck > 0 and self.step % ck == 0:
                            self.save_checkpoint(out / "checkpoint.h5", overwrite=True)
                        if self.step % r.check_every == 0 or self.step - begin >= limit:
                            rms, worst = self.rest_measures()
                            e = self.energies()
                            e.update(step=self.step, time=self.time, rms_speed=rms,
                                     max_unbalanced=worst)
                            energy_rows.append(e)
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
                snap = self._snapshot_of(self._last_rows)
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
        final = self.snapshot()
        meta_rest = at_rest if r.until_rest else None
        with par.collective(self.comm):
            if root:
                sg.write(out / "final.h5", final, overwrite=self.overwrite)
        self.save_checkpoint(out / "checkpoint.h5", overwrite=True)
        if not grid_rows:
            grid_rows.append(self._grid_rows())
        field = self.stress_field()
        migrated = int(self._sum([self.migrated])[0])
        cross = int(self._sum([self.cross_pair_steps])[0]) // 2
        with par.collective(self.comm):
            if root:
                self._write_csv(out / "energy.csv", energy_rows, self.overwrite)
                self._write_csv(out / "grid_stress.csv",
                                [row for rows in grid_rows for row in rows], self.overwrite)
                field.to_vtk(out / "grid_stress.vti", overwrite=self.overwrite)
                if r.until_rest and not at_rest and self.progress:
                    print(f"refdem: max_time reached at t = {self.time:g} s before rest (rms "
                          f"speed {rms:.3g} m/s, largest unbalanced force {worst:.3g} x "
                          f"weight); the final state is not at rest", file=sys.stderr)
                with atomic_output(out / "run.txt", self.overwrite) as tmp:
                    tmp.write_text(
                        f"steps {self.step}\ntime {self.time}\nat_rest {meta_rest}\n"
                        f"rms_speed {rms}\nmax_unbalanced {worst}\nwall_seconds {wall}\n"
                        f"ranks {self.size}\nblocks {' '.join(map(str, self.dom.shape))}\n"
                        f"migrated {migrated}\ncross_block_contact_steps {cross}\n"
                        f"rebuilds {self.rebuilds}\n")
        if self.progress:
            self._log("done", t0, 0, self.step, rms, worst)
            if self.size > 1:
                print(f"refdem: {self.size} ranks, blocks {list(self.dom.shape)}: {migrated} "
                      f"particles migrated, {cross} contact-steps across blocks",
                      file=sys.stderr)
        steps_run = self.step - self._step0
        return RunResult(self.step, self.time, bool(at_rest), float(rms), float(worst), wall,
                         self.n * steps_run / wall if wall > 0 else 0.0, out)

    def _stop_signal(self):
        """The signal (SIGINT, SIGTERM) that asked the run to stop, agreed by every rank (one
        small Allreduce): all ranks stop at the same step; 0 to go on."""
        buf = np.array([stop_requested()], np.int64)
        self.dom.allreduce_max(buf)
        return int(buf[0])

    def _grid_rows(self):
        field = self.stress_field()
        if self.rank != 0:
            return []
        t = field.to_frame()
        t.insert(0, "step", self.step)
        t.insert(1, "time", self.time)
        return t.to_dict("records")

    def write_blocks(self, path, overwrite=None):
        """The block boundaries now (VTK unstructured grid, one hexahedron per block with its
        rank and particle count; outer faces drawn at the particles' extent); collective. An
        existing file is refused unless ``overwrite`` (default: the simulation's)."""
        counts = np.zeros(self.size)
        counts[self.rank] = self.nown
        self.dom.allreduce_sum(counts)
        lo, hi = self.dom.bounding_box(self.x[:self.nown], self.radius[:self.nown])
        if self.rank != 0:
            return None
        import pyvista as pv

        cells, points = [], []
        for r in range(self.size):
            blo, bhi = self.dom.block_bounds(r)
            blo = np.where(np.isfinite(blo), blo, lo - self.r_max)
            bhi = np.where(np.isfinite(bhi), bhi, hi + self.r_max)
            base = len(points)
            for z in (0, 1):
                for y, x in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    points.append([(blo, bhi)[x][0], (blo, bhi)[y][1], (blo, bhi)[z][2]])
            cells.append([8] + list(range(base, base + 8)))
        # VTK hexahedron order: bottom face then top face, counter-clockwise
        pts = np.array(points)
        order = [0, 3, 2, 1, 4, 7, 6, 5]
        for c in cells:
            c[1:] = [c[1 + k] for k in order]
        grid = pv.UnstructuredGrid(np.array(cells).ravel(),
                                   np.full(len(cells), pv.CellType.HEXAHEDRON), pts)
        grid.cell_data["rank"] = np.arange(self.size)
        grid.cell_data["particles"] = counts
        with atomic_output(path, self.overwrite if overwrite is None else overwrite) as tmp:
            grid.save(str(tmp))
        return Path(path)

    @staticmethod
    def _write_csv(path, rows, overwrite=False):
        if not rows:
            return
        keys = list(rows[0])
        with atomic_output(path, overwrite) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for row in rows:
                w.writerow(row)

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
