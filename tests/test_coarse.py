"""Coarse-graining (docs/coarse-graining.md): the kernels, the exact line integrals against a
naive twin, the integral identities, the balance of momentum, periodic images, merged sums."""

import math
from pathlib import Path

import numpy as np
import pytest

import stressgrid as sg
from naive_cg import gaussian_norm, naive_cg

ROOT = Path(__file__).resolve().parents[1]


def _weber_sum(snap):
    """-Σ f ⊗ (x_i - x_j) over the contacts, and -Σ f_w ⊗ (x_i - c_w) over wall contacts."""
    li = snap.min_image(snap.x[snap.contact_i] - snap.x[snap.contact_j])
    lw = snap.x[snap.wall_i] - snap.wall_point
    return -(np.einsum("ka,kb->ab", snap.contact_force, li)
             + np.einsum("ka,kb->ab", snap.wall_force, lw))


@pytest.mark.parametrize("kernel", ["lucy", "gaussian", "heaviside"])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_kernels_integrate_to_one(kernel, d):
    w = 0.7
    c = 3 * w if kernel == "gaussian" else w
    nodes, weights = np.polynomial.legendre.leggauss(80)
    r = 0.5 * c * (nodes + 1)
    dims = {1: "z", 2: "xz", 3: "xyz"}[d]
    val = sg.coarse.kernel_value(kernel, w, r, dims=dims)
    surface = {1: 2.0, 2: 2 * math.pi * r, 3: 4 * math.pi * r ** 2}[d]
    assert 0.5 * c * np.sum(weights * val * surface) == pytest.approx(1.0, abs=1e-13)
    assert sg.coarse.kernel_value(kernel, w, [c * 1.0000001], dims=dims)[0] == 0.0
    if kernel == "gaussian":
        # the cut Gaussian is shifted to reach 0 at its cutoff: continuous there
        assert sg.coarse.kernel_value(kernel, w, [c * (1 - 1e-9)], dims=dims)[0] < 1e-9
        ref = (np.exp(-0.25 / (2 * w * w)) - np.exp(-c * c / (2 * w * w))) / gaussian_norm(w, c, d)
        assert sg.coarse.kernel_value(kernel, w, [0.5], dims=dims)[0] == pytest.approx(ref, rel=1e-13)


@pytest.mark.parametrize("kernel,width", [("lucy", 0.9e-3), ("gaussian", 0.35e-3)])
@pytest.mark.parametrize("dims", ["xyz", "xz", "z"])
def test_fast_path_equals_the_naive_twin_on_ellipsoids(kernel, width, dims):
    """Random, dynamic ellipsoids whose contact points are off the line of centres: density,
    momentum and contact stress equal loops over everything with numerical quadrature of each
    line integral, to 1e-10."""
    snap = sg.examples.random_assembly(40, seed=5, ellipsoids=True)
    lo, hi = snap.extent()
    pts = lo + np.random.default_rng(1).random((6, 3)) * (hi - lo)
    kept = tuple(a in dims for a in "xyz")
    f = sg.coarse_grain(snap, kernel, width, points=pts, bounds=(lo - 1e-3, hi + 1e-3),
                        dims=dims)
    vol = np.prod([(hi - lo + 2e-3)[a] for a in range(3) if not kept[a]])
    rho, p, s = naive_cg(snap, pts, kernel, width, kept, vol)
    assert np.abs(f.density - rho).max() <= 1e-10 * rho.max()
    assert np.abs(f.momentum - p).max() <= 1e-10 * np.abs(p).max()
    assert np.abs(f.contact_stress - s).max() <= 1e-10 * np.abs(s).max()
    assert np.abs(s).max() > 0 and rho.max() > 0



FIELDS_1D = ("density", "momentum", "contact_stress", "traction", "number_density",
             "solid_fraction", "coordination_density", "fabric")


@pytest.mark.parametrize("kernel,width", [("lucy", 0.9e-3), ("gaussian", 0.35e-3),
                                          ("heaviside", 0.9e-3)])
@pytest.mark.parametrize("dims", ["x", "y", "z"])
def test_profile_pass_equals_the_general_pass(kernel, width, dims):
    """A profile on a mesh has its own pass (both segments of a contact at once, primitives of
    the 1-D kernel): every field equals the general pass at the same points to 1e-12, walls
    included, with averaging bounds that cut through the assembly (paths clipped)."""
    snap = sg.examples.random_assembly(120, seed=11, ellipsoids=True)
    lo, hi = snap.extent()
    lo, hi = lo + 0.7e-3, hi - 0.9e-3       # the slab cuts particles and paths
    lo[2] -= 0.8e-3                         # and keeps the floor's contacts
    a = "xyz".index(dims)
    lo[a], hi[a] = lo[a] - 1e-3, hi[a] + 1e-3
    f = sg.coarse_grain(snap, kernel, width, mesh=17, bounds=(lo, hi), dims=dims)
    pts = f.coordinates.reshape(-1, 3)
    g = sg.coarse_grain(snap, kernel, width, points=pts, bounds=(lo, hi), dims=dims)
    for name in FIELDS_1D:
        x, y = getattr(f, name), getattr(g, name)
        x = x.reshape(y.shape)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name    # fabric where no particle
        x, y = np.nan_to_num(x), np.nan_to_num(y)
        scale = np.abs(y).max()
        assert scale > 0, name
        assert np.abs(x - y).max() <= 1e-12 * scale, name


def test_periodic_profile_pass_equals_the_replicated_box():
    """The profile pass on a periodic box (kept axis periodic: images; averaged axes periodic:
    no clipping) equals the general pass on the 3 x 3 x 3 replica at the same points."""
    per, rep, L = _periodic_pair()
    for dims in ("x", "z"):
        f = sg.coarse_grain(per, "lucy", 1.3e-3, mesh=9, dims=dims)
        pts = f.coordinates.reshape(-1, 3)
        lo, hi = np.zeros(3), np.full(3, L)
        a = "xyz".index(dims)
        lo[a], hi[a] = -L, 2 * L
        g = sg.coarse_grain(rep, "lucy", 1.3e-3, points=pts, bounds=(lo, hi), dims=dims)
        for name in ("density", "momentum", "contact_stress"):
            x, y = getattr(f, name), getattr(g, name)
            x = x.reshape(y.shape)
            assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max(), (dims, name)

def _exact_nodes_1d(snap, c, axis=2):
    """Gauss–Legendre nodes and weights (3 per piece) between every breakpoint of a 1-D Lucy
    profile: the profile is a polynomial of degree <= 5 on each piece, so the rule is exact."""
    ends = [snap.x[:, axis], snap.contact_point[:, axis], snap.wall_point[:, axis]]
    br = np.concatenate([e + s * c for e in ends for s in (-1.0, 0.0, 1.0)])
    br = np.unique(br)
    t, w = np.polynomial.legendre.leggauss(3)
    a, b = br[:-1], br[1:]
    nodes = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * t).ravel()
    weights = (0.5 * (b - a)[:, None] * w).ravel()
    return nodes, weights


@pytest.mark.parametrize("ellipsoids", [False, True])
def test_integrals_of_a_depth_profile_are_exact(ellipsoids):
    """A 1-D Lucy profile integrated exactly (Gauss–Legendre between its breakpoints): mass,
    momentum and contact stress are Σ m, Σ m v and -Σ f ⊗ l (walls included) to 1e-12."""
    snap = sg.examples.random_assembly(120, seed=7, ellipsoids=ellipsoids)
    c = 0.8e-3
    z, wz = _exact_nodes_1d(snap, c)
    lo, hi = snap.extent()
    lo, hi = lo - 1e-3, hi + 1e-3
    pts = np.zeros((len(z), 3))
    pts[:, 2] = z
    f = sg.coarse_grain(snap, "lucy", c, points=pts, bounds=(lo, hi), dims="z")
    area = (hi[0] - lo[0]) * (hi[1] - lo[1])
    mass = area * np.sum(wz * f.density)
    assert mass == pytest.approx(snap.mass.sum(), rel=1e-12)
    mom = area * np.einsum("k,ka->a", wz, f.momentum)
    ref_p = (snap.mass[:, None] * snap.v).sum(axis=0)
    assert np.abs(mom - ref_p).max() <= 1e-12 * np.abs(snap.mass[:, None] * snap.v).sum()
    sig = area * np.einsum("k,kab->ab", wz, f.contact_stress)
    ref = _weber_sum(snap)
    assert np.abs(sig - ref).max() <= 1e-12 * np.abs(ref).max()


def test_integrals_on_a_3d_mesh_converge():
    """In 3-D the mesh sum is a quadrature of the field: mass and stress converge to Σ m and
    -Σ f ⊗ l as the mesh is refined (error falls at least 8x per halving of the spacing)."""
    snap = sg.examples.random_assembly(64, seed=3, ellipsoids=True)
    lo, hi = snap.extent()
    lo, hi = lo - 1.2e-3, hi + 1.2e-3
    errs = []
    for n in (12, 24):
        f = sg.coarse_grain(snap, "lucy", 1.0e-3, mesh=(n, n, n), bounds=(lo, hi))
        m = f.integral("density")
        s = f.integral("contact_stress")
        ref = _weber_sum(snap)
        errs.append((abs(m / snap.mass.sum() - 1), np.abs(s - ref).max() / np.abs(ref).max()))
    assert errs[1][0] < errs[0][0] / 8 and errs[1][1] < errs[0][1] / 8
    assert errs[1][0] < 1e-4 and errs[1][1] < 1e-3


def _balanced(snap):
    """The snapshot with its contact and wall forces changed (least change) so that every
    particle is in equilibrium, and at rest."""
    n = snap.n_particles
    nc, nw = snap.n_contacts, snap.n_wall_contacts
    A = np.zeros((3 * n, 3 * (nc + nw)))
    for k in range(nc):
        for a in range(3):
            A[3 * snap.contact_i[k] + a, 3 * k + a] += 1
            A[3 * snap.contact_j[k] + a, 3 * k + a] -= 1
    for k in range(nw):
        for a in range(3):
            A[3 * snap.wall_i[k] + a, 3 * (nc + k) + a] += 1
    f0 = np.concatenate([snap.contact_force.ravel(), snap.wall_force.ravel()])
    rhs = -(snap.mass[:, None] * snap.gravity).ravel() - A @ f0
    f = f0 + np.linalg.lstsq(A, rhs, rcond=None)[0]
    assert np.abs(A @ f + (snap.mass[:, None] * snap.gravity).ravel()).max() < 1e-15
    parts = snap.particles.copy()
    for col in ("vx", "vy", "vz", "wx", "wy", "wz"):
        parts[col] = 0.0
    con = snap.contacts.copy()
    con[["fx", "fy", "fz"]] = f[:3 * nc].reshape(-1, 3)
    wal = snap.wall_contacts.copy()
    wal[["fx", "fy", "fz"]] = f[3 * nc:].reshape(-1, 3)
    for a in "xyz":
        parts[f"a{a}"] = 0.0
        parts[f"dw{a}"] = 0.0
    return sg.Snapshot(parts, con, wal, gravity=snap.gravity, walls=True)


@pytest.mark.parametrize("kernel", ["lucy", "gaussian"])
@pytest.mark.parametrize("dims", ["xyz", "xz"])
def test_static_bed_balances_momentum_at_every_point(kernel, dims):
    """A bed in equilibrium: ∇·sigma + rho g + t = 0 at every mesh point (the divergence from
    the kernel's exact derivative) to 1e-10 of rho g; and the wall traction is needed for it."""
    snap = _balanced(sg.examples.random_assembly(60, seed=11))
    lo, hi = snap.extent()
    f = sg.coarse_grain(snap, kernel, 0.9e-3 if kernel == "lucy" else 0.3e-3,
                        mesh=(9, 9, 9) if dims == "xyz" else (9, 9),
                        bounds=(lo - 1e-3, hi + 1e-3), dims=dims, derivatives=True)
    rg = np.abs(f.body_force).max()
    res = f.contact_stress_divergence + f.body_force + f.traction
    assert np.abs(res).max() <= 1e-10 * rg
    assert np.abs(f.balance_residual()).max() <= 1e-10 * rg
    assert np.abs(f.traction).max() > 1e-3 * rg          # the floor carries the bed
    assert np.abs(f.contact_stress_divergence + f.body_force).max() > 1e-3 * rg


def test_dynamic_frame_balances_momentum():
    """Random dynamic data: with accelerations from the forces, ∂p/∂t + ∇·(rho V V) =
    ∇·sigma + rho g + t holds to round-off (∂p/∂t = Σ m a phi - ∇·(Σ m v v phi))."""
    snap = sg.examples.random_assembly(60, seed=4, ellipsoids=True)
    lo, hi = snap.extent()
    f = sg.coarse_grain(snap, "lucy", 1e-3, mesh=(7, 7, 7), bounds=(lo, hi),
                        derivatives=True, kinematics="derived")
    scale = np.abs(f.momentum_rate).max()
    assert np.abs(f.balance_residual()).max() <= 1e-10 * scale
    lhs = f.momentum_rate + f.flux_divergence          # ∂p/∂t + ∇·(Σ m v v phi)
    rhs = f.contact_stress_divergence + f.body_force + f.traction
    assert np.abs(lhs - rhs).max() <= 1e-10 * scale


def test_refdem_frames_balance_momentum_in_time():
    """Three consecutive frames of a refdem run (exact accelerations): the centred difference
    of the momentum density plus the flux divergence equals ∇·sigma_contact + rho g + t within
    the difference's O(dt²) error, and exactly with the frame's accelerations."""
    refdem = pytest.importorskip("refdem")
    rng = np.random.default_rng(2)
    x = np.stack(np.meshgrid(*[np.arange(4) * 2.1e-3 + 2e-3] * 3, indexing="ij"), -1)
    x = x.reshape(-1, 3) + rng.uniform(-2e-4, 2e-4, (64, 3))
    v = rng.normal(0, 0.05, (64, 3))
    r = np.full(64, 1.1e-3)
    sim = refdem.Simulation.from_state(
        x, r, v=v, material={"youngs_modulus": 1e7, "poisson_ratio": 0.25, "density": 2650.0,
                             "friction": 0.5, "damping_ratio": 0.3},
        container={"lo": [0, 0, 0], "hi": [0.012, 0.012, 0.012]},
        run={"dt": 1e-6, "steps": 1}, progress=False)
    sim.advance(2000)
    frames = []
    for _ in range(3):
        frames.append(sim.snapshot())
        sim.advance(1)
    kw = dict(mesh=(6, 6, 6), bounds=((0, 0, 0), (0.012, 0.012, 0.012)), derivatives=True)
    mid = sg.coarse_grain(frames[1], "lucy", 2.5e-3, kinematics="data", **kw)
    before, after = (sg.coarse_grain(fr, "lucy", 2.5e-3, **kw) for fr in (frames[0], frames[2]))
    dt = frames[2].meta["time"] - frames[1].meta["time"]
    dpdt = (after.momentum - before.momentum) / (2 * dt)
    rhs = mid.contact_stress_divergence + mid.body_force + mid.traction - mid.flux_divergence
    scale = np.abs(rhs).max()
    assert scale > 0 and mid.sums.buffer[:, sg.coarse.K.CONTACT].any()
    assert np.abs(mid.momentum_rate - rhs).max() <= 1e-8 * scale
    assert np.abs(dpdt - rhs).max() <= 2e-3 * scale


def _periodic_pair():
    """A periodic cube of particles with contacts across its faces, and the same particles
    replicated 3 x 3 x 3 without periodicity (contacts joined to the nearest image)."""
    rng = np.random.default_rng(8)
    side, L = 4, 4e-3
    idx = np.argwhere(np.ones((side,) * 3, bool))
    x = (idx + 0.5) * 1e-3 + rng.uniform(-5e-5, 5e-5, idx.shape)
    n = len(x)
    r = np.full(n, 0.55e-3)
    v = rng.normal(0, 0.01, (n, 3))
    site = {tuple(s): k for k, s in enumerate(idx)}
    pairs = [(k, site[tuple((s + d) % side)]) for k, s in enumerate(idx)
             for d in np.eye(3, dtype=int)]
    pi, pj = np.array(pairs).T
    d = x[pj] - x[pi]
    d -= L * np.round(d / L)
    cp = x[pi] + 0.5 * d + rng.uniform(-3e-5, 3e-5, d.shape)
    f = rng.normal(0, 1e-3, d.shape) - 2e-3 * d / np.linalg.norm(d, axis=1)[:, None]
    mass = 2650 * 4 / 3 * np.pi * r ** 3
    per = sg.Snapshot({"id": np.arange(n), "x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
                       "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2], "radius": r, "mass": mass},
                      {"i": pi, "j": pj, "cx": cp[:, 0], "cy": cp[:, 1], "cz": cp[:, 2],
                       "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]},
                      gravity=(0, 0, -9.81), domain=((0, 0, 0), (L, L, L)),
                      periodic=(True, True, True))
    shifts = np.argwhere(np.ones((3, 3, 3), bool)) - 1
    X = np.concatenate([x + s * L for s in shifts])
    ci, cj, CP, F = [], [], [], []
    for k, s in enumerate(shifts):
        ci.append(pi + k * n)
        # j's image nearest to this copy of i, when it is one of the copies
        xj = x[pi] + s * L + d
        img = np.round((xj - x[pj]) / L).astype(int)
        kk = np.array([np.flatnonzero((shifts == t).all(axis=1))[0] if np.all(np.abs(t) <= 1)
                       else -1 for t in img])
        keep = kk >= 0
        cj.append(pj[keep] + kk[keep] * n)
        ci[-1] = ci[-1][keep]
        CP.append(cp[keep] + s * L)
        F.append(f[keep])
    ci, cj, CP, F = (np.concatenate(a) for a in (ci, cj, CP, F))
    N = len(X)
    rep = sg.Snapshot({"id": np.arange(N), "x": X[:, 0], "y": X[:, 1], "z": X[:, 2],
                       "vx": np.tile(v[:, 0], 27), "vy": np.tile(v[:, 1], 27),
                       "vz": np.tile(v[:, 2], 27), "radius": np.tile(r, 27),
                       "mass": np.tile(mass, 27)},
                      {"i": ci, "j": cj, "cx": CP[:, 0], "cy": CP[:, 1], "cz": CP[:, 2],
                       "fx": F[:, 0], "fy": F[:, 1], "fz": F[:, 2]}, gravity=(0, 0, -9.81))
    return per, rep, L


def test_periodic_kernel_wraps_like_a_replicated_box():
    """The periodic field equals the field of the 3 x 3 x 3 replica (contacts joined to their
    nearest image) at the same points, to 1e-12; the mesh wraps, points wrap."""
    per, rep, L = _periodic_pair()
    f = sg.coarse_grain(per, "lucy", 1.3e-3, mesh=(5, 5, 5))
    pts = f.coordinates.reshape(-1, 3)
    g = sg.coarse_grain(rep, "lucy", 1.3e-3, points=pts, bounds=((-L,) * 3, (2 * L,) * 3))
    for name in ("density", "momentum", "contact_stress", "coordination"):
        a = getattr(f, name).reshape(len(pts), -1)
        b = getattr(g, name).reshape(len(pts), -1)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name
    shifted = sg.coarse_grain(per, "lucy", 1.3e-3, points=pts + np.array([L, -2 * L, 0]))
    assert np.allclose(shifted.contact_stress, g.contact_stress, rtol=0,
                       atol=1e-12 * np.abs(g.contact_stress).max())
    # a periodic mesh spans the period; a kernel wider than half of it is refused
    with pytest.raises(sg.InputError, match="span the period"):
        sg.coarse_grain(per, "lucy", 1e-3, mesh=(4, 4, 4), bounds=((0, 0, 0), (L / 2, L, L)))
    with pytest.raises(sg.InputError, match="half the periodic length"):
        sg.coarse_grain(per, "lucy", 0.6 * L, mesh=(4, 4, 4))


def test_sums_of_owned_parts_add_up_and_threads_do_not_change_results():
    snap = sg.examples.random_assembly(200, seed=9, ellipsoids=True)
    lo, hi = snap.extent()
    mesh = sg.CGMesh(lo, hi, "xyz", shape=(6, 5, 7))
    whole = sg.cg_sums(snap, mesh, width=1e-3)
    rng = np.random.default_rng(0)
    part = rng.random(snap.n_particles) < 0.4
    a = sg.cg_sums(snap, mesh, width=1e-3, owned=part)
    b = sg.cg_sums(snap, mesh, width=1e-3, owned=~part)
    assert np.allclose((a + b).buffer, whole.buffer, rtol=1e-13,
                       atol=1e-13 * np.abs(whole.buffer).max(axis=0))
    with sg.threads(1):
        one = sg.cg_sums(snap, mesh, width=1e-3).buffer
    with sg.threads(2):
        two = sg.cg_sums(snap, mesh, width=1e-3).buffer
    assert np.array_equal(one, two)



def test_slabs_of_a_large_mesh_do_not_change_results():
    """A buffer too big to copy per chunk is split into slabs of the mesh, one a thread, and a
    thread skips the blocks of items that cannot reach its slab: bitwise equal to one thread,
    on a plain and a periodic box, on a mesh and on given points (each buffer over 1 MiB)."""
    snap = sg.examples.random_assembly(1000, seed=4, ellipsoids=True)
    lo, hi = snap.extent()
    per, _, L = _periodic_pair()
    pts = lo + np.random.default_rng(2).random((3000, 3)) * (hi - lo)
    cases = [(snap, dict(mesh=sg.CGMesh(lo, hi, "xyz", shape=(16, 15, 14)))),
             (snap, dict(mesh=sg.CGMesh(lo, hi, "xyz", points=pts))),
             (per, dict(mesh=sg.CGMesh((0, 0, 0), (L, L, L), "xyz", shape=(15, 15, 15))))]
    for s, kw in cases:
        assert kw["mesh"].n_points * sg.coarse.K.NSLOT * 8 > sg.coarse.SMALL_BUFFER
        with sg.threads(1):
            one = sg.cg_sums(s, width=1.3e-3, **kw).buffer
        with sg.threads(2):
            two = sg.cg_sums(s, width=1.3e-3, **kw).buffer
        assert np.abs(one[:, sg.coarse.K.CONTACT]).max() > 0
        assert np.array_equal(one, two)

def test_a_cell_shaped_kernel_converges_to_the_box_formulas():
    """``dims="0"`` with a cell as bounds is the cell-shaped Heaviside kernel: the contact
    stress is -(1/V) Σ f ⊗ (the part of each branch path inside the cell). It tends to the
    cell's Weber stress like 1/L as the cell grows (only contacts across its faces differ), and
    stays within 10 % of Bagi's, which also counts those contacts by their sides."""
    snap = sg.examples.random_assembly(1728, seed=1)
    lo, hi = snap.extent()
    mid = 0.5 * (lo + hi)
    halves = (1.5e-3, 2.5e-3, 3.5e-3, 4.5e-3)
    ew, eb = [], []
    for half in halves:
        box = (mid - half, mid + half)
        f = sg.coarse_grain(snap, "heaviside", mesh=1, bounds=box, dims="0")
        mean = f.contact_stress.reshape(3, 3)
        weber = sg.stress(snap, "weber", region=box)
        bagi = sg.stress(snap, "bagi", region=box)
        ew.append(np.abs(mean - weber).max() / np.abs(weber).max())
        eb.append(np.abs(mean - bagi).max() / np.abs(bagi).max())
    rate = np.polyfit(np.log(halves), np.log(ew), 1)[0]
    assert -1.3 < rate < -0.8
    assert max(eb) < 0.1 and all(b < w for b, w in zip(eb, ew))


def test_settled_liggghts_bed_depth_profile_carries_its_weight():
    """The bundled LIGGGHTS bed (at rest to 1e-6 of a weight): σ_zz(z) is the weight above z
    less what the side walls carry, ∫_z^top (rho g_z + t_z) dz', to 1e-3 of the floor stress;
    the side walls' share (the Janssen correction) is the difference from the plain
    overburden ∫ rho g_z, 3 % of it at the floor of this shallow bed."""
    d = ROOT / "data" / "liggghts_bed"
    snap = sg.read(d / "bed.atoms.dump", format="liggghts", contacts=d / "bed.pairs.dump",
                   walls=d / "bed.walls.dump", input=d / "in.bed")
    lo, hi = np.array([0.0, 0.0, -1e-3]), np.array([0.021, 0.021, 0.04])
    n = 2000
    f = sg.coarse_grain(snap, "lucy", 3e-3, mesh=n, bounds=(lo, hi), dims="z")
    z = f.coordinates[0, 0, :, 2]
    szz = f.stress[0, 0, :, 2, 2]
    load = f.body_force[0, 0, :, 2] + f.traction[0, 0, :, 2]
    h = z[1] - z[0]
    # ∫ from z to the top by the midpoint rule of the mesh (the profile is smooth)
    above = np.cumsum((load * h)[::-1])[::-1] - 0.5 * load * h
    floor = np.abs(szz).max()
    inside = z > 2e-3
    assert np.abs(szz - above)[inside].max() <= 1e-3 * floor
    body = f.body_force[0, 0, :, 2]
    overburden = np.cumsum((body * h)[::-1])[::-1] - 0.5 * body * h
    assert np.abs(szz - overburden)[inside].max() <= 5e-2 * floor
    assert np.abs(szz - overburden)[inside].max() > 10 * np.abs(szz - above)[inside].max()


@pytest.mark.slow
def test_cli_writes_a_profile_a_field_and_a_series(tmp_path):
    import subprocess
    import sys

    import pandas as pd

    d = ROOT / "data" / "liggghts_bed"
    base = [sys.executable, "-m", "stressgrid", "cg", str(d / "bed.atoms.dump"),
            str(d / "bed.pairs.dump"), str(d / "bed.walls.dump"), "--format", "liggghts",
            "--script", str(d / "in.bed"), "--width", "0.003"]
    r = subprocess.run(base + ["--mesh", "60", "--dims", "z", "--bounds",
                               "0,0,-0.001,0.021,0.021,0.04", "-o", str(tmp_path / "p.csv"),
                               "--plot", str(tmp_path / "p.png")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "p.csv")
    snap = sg.read(d / "bed.atoms.dump", format="liggghts", contacts=d / "bed.pairs.dump",
                   walls=d / "bed.walls.dump", input=d / "in.bed")
    ref = sg.coarse_grain(snap, "lucy", 0.003, mesh=60, dims="z",
                          bounds=((0, 0, -0.001), (0.021, 0.021, 0.04)))
    np.testing.assert_allclose(table["szz"], ref.stress[0, 0, :, 2, 2], rtol=1e-12, atol=1e-9)
    assert (tmp_path / "p.png").stat().st_size > 10_000
    r = subprocess.run(base + ["--mesh", "6x6x8", "-o", str(tmp_path / "f.vti")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import pyvista as pv

    img = pv.read(tmp_path / "f.vti")
    assert img.n_points == 6 * 6 * 8 and "stress" in img.point_data
    # bad input: one line, non-zero exit, nothing written
    for bad, msg in ((["--mesh", "6x6"], "mesh"), (["--mesh", "8", "--dims", "z",
                                                       "--kernel", "heaviside", "--cutoff",
                                                       "0.01"], "cutoff"),
                     (["--mesh", "8", "--dims", "z", "--frames", "0:1", "--time-width", "1"],
                      "--at")):
        r = subprocess.run(base + bad + ["-o", str(tmp_path / "bad.csv")], capture_output=True,
                           text=True)
        assert r.returncode != 0 and msg in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "bad.csv").exists()


def test_time_average_of_frames_weights_them():
    def at_time(seed, t):
        s = sg.examples.random_assembly(80, seed=seed)
        return sg.Snapshot(s.particles, s.contacts, s.wall_contacts, gravity=s.gravity,
                           walls=True, time=t)

    a, b = at_time(1, 0.0), at_time(2, 1.0)
    lo, hi = a.extent()
    kw = dict(mesh=(4, 4, 4), bounds=(lo, hi))
    fa, fb = (sg.coarse_grain(s, "lucy", 1e-3, **kw) for s in (a, b))
    avg = sg.coarse_grain_frames([a, b], "lucy", 1e-3, **kw)
    np.testing.assert_allclose(avg.density, 0.5 * (fa.density + fb.density), rtol=1e-13)
    np.testing.assert_allclose(avg.contact_stress, 0.5 * (fa.contact_stress + fb.contact_stress),
                               rtol=1e-12, atol=1e-12 * np.abs(fa.contact_stress).max())
    # the velocity of the average is <p>/<rho>, not the mean of the velocities
    mass = (fa.density + fb.density) > 0
    assert mass.sum() > 10
    total = (fa.density + fb.density)[mass]
    np.testing.assert_allclose(avg.velocity[mass], (fa.momentum + fb.momentum)[mass]
                               / total[:, None], rtol=1e-12)
    # a time kernel about t = 0.2 s of width 1 s weighs frame a by Lucy(0.2), b by Lucy(0.8)
    sm = sg.coarse_grain_frames([a, b], "lucy", 1e-3, time_kernel="lucy", time_width=1.0,
                                at=0.2, **kw)
    wa, wb = sg.coarse.kernel_value("lucy", 1.0, [0.2, 0.8], dims="x")
    ref = (wa * fa.density + wb * fb.density) / (wa + wb)
    np.testing.assert_allclose(sm.density, ref, rtol=1e-12)


def test_fabric_and_coordination_of_two_spheres():
    """Two spheres touching along x: each has one contact, fabric diag(1, 0, 0); their
    coordination is 1 wherever the kernel sees them."""
    snap = sg.examples.two_spheres()
    lo, hi = snap.extent()
    f = sg.coarse_grain(snap, "lucy", 2.0, mesh=(4, 3, 3), bounds=(lo, hi))
    seen = f.number_density > 0
    assert seen.sum() > 10
    np.testing.assert_allclose(f.coordination[seen], 1.0, rtol=1e-14)
    fab = f.fabric[seen]
    np.testing.assert_allclose(fab[:, 0, 0], 1.0, rtol=1e-14)
    assert np.abs(fab[:, 1:, :]).max() < 1e-14 and np.abs(fab[:, :, 1:]).max() < 1e-14


@pytest.mark.slow
def test_cli_series_and_average_of_frames(tmp_path):
    """`--frames A:B --pvd` writes one .vti per frame and a ParaView collection; `--average`
    gives the average of the frames' fields."""
    import subprocess
    import sys
    import xml.etree.ElementTree as ET

    import pandas as pd

    frames = []
    with sg.FrameWriter(tmp_path / "run.h5") as out:
        for k in range(3):
            s = sg.examples.random_assembly(64, seed=k)
            s = sg.Snapshot(s.particles, s.contacts, s.wall_contacts, gravity=s.gravity,
                            walls=True, time=0.1 * k, step=100 * k)
            out.append(s)
            frames.append(s)
    lo, hi = frames[0].extent()
    bounds = ",".join(f"{v:.17g}" for v in (*lo, *hi))
    base = [sys.executable, "-m", "stressgrid", "cg", str(tmp_path / "run.h5"), "--width",
            "0.001", "--bounds", bounds, "--frames", "0:3"]
    r = subprocess.run(base + ["--mesh", "3x3x4", "--pvd", str(tmp_path / "s.pvd")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    sets = ET.parse(tmp_path / "s.pvd").getroot().findall(".//DataSet")
    assert [float(d.get("timestep")) for d in sets] == pytest.approx([0.0, 0.1, 0.2])
    assert all((tmp_path / d.get("file")).exists() for d in sets)
    r = subprocess.run(base + ["--mesh", "5", "--dims", "z", "--average", "-o",
                               str(tmp_path / "avg.csv")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = pd.read_csv(tmp_path / "avg.csv")
    ref = np.mean([sg.coarse_grain(s, "lucy", 0.001, mesh=5, dims="z", bounds=(lo, hi))
                   .contact_stress[0, 0, :, 2, 2] for s in frames], axis=0)
    np.testing.assert_allclose(got["czz"], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
