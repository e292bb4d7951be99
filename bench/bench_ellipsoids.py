"""Benchmark: cost per particle-step of a settled ellipsoid bed against a sphere bed of the same
count and size (one core).

Run by hand:  .venv/bin/python bench/bench_ellipsoids.py [--n 500] [--steps 5000]

Both beds are deposited by refdem from the same case (radii 1.0-2.5 mm, the paper's three aspect
ratios for the ellipsoids, a 3 x 3 cm container, E = 1e7 Pa so that deposition takes minutes,
rolling damping 0.02) until rest (the spheres, without rolling resistance, keep a few rolling
on the floor; their cost is that of a settled bed all the same). Then segments of ``--steps``
steps of the sphere bed and of the ellipsoid bed alternate ``--repeat`` times, and the best of
each is reported, so that both see the same state of this noisy machine. Also reported per
ellipsoid bed: its statics at rest (vertical wall forces over the weight, Bagi's and Weber's
RAI). Reported: particle-steps per second, the cost ratio, contacts per particle,
narrow-phase calls (pairs whose bounding spheres overlap and that the centre-line separating
axis does not part) per contact, and Perram–Wertheim Newton iterations per call.
"""

from __future__ import annotations

import argparse
import time

import refdem

CASE = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
wall_friction = 0.5
damping_ratio = 0.55
{rolling}

[particles]
count = {n}
radius = [0.001, 0.0025]
shape = "{shape}"
aspect = [{ba}, {ca}]
seed = 3
placement = "lattice"
region = {{ lo = [0.0, 0.0, 0.0], hi = [0.03, 0.03, 0.3] }}

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.03, 0.03, 0.3]

[run]
dt = 1e-5
until_rest = true
max_time = 6.0
check_every = 2000

[output]
frames = false
"""


def settled(n, shape, aspect, out):
    import tomllib

    text = CASE.format(n=n, shape=shape, ba=aspect[0], ca=aspect[1],
                       rolling="rolling_damping = 0.02" if shape == "ellipsoid" else "")
    sim = refdem.Simulation.from_config(refdem.config.from_dict(tomllib.loads(text)),
                                        out_dir=out, progress=False, overwrite=True)
    result = sim.run()
    return sim, result


def best_rate(sim, steps):
    if sim.ellipsoid:
        sim.stats[:] = 0
    t = time.perf_counter()
    sim.advance(steps)
    return sim.n * steps / (time.perf_counter() - t)


def statics(sim):
    import stressgrid as sg

    snap = sim.snapshot()
    table = sg.compare(snap)
    weight = snap.mass.sum() * 9.81
    return (snap.wall_force[:, 2].sum() / weight, table.loc["bagi", "rai"],
            table.loc["weber", "rai"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    sph, r = settled(a.n, "sphere", (1.0, 1.0), "/tmp/bench_ell_sphere")
    print(f"spheres: {a.n}, at rest {r.at_rest} after {r.time:.2f} s, "
          f"{sph.counts[0] / sph.n:.2f} contacts per particle", flush=True)
    sph.advance(200)
    for aspect in ((0.8, 0.6), (0.8, 0.4), (0.6, 0.4)):
        ell, r = settled(a.n, "ellipsoid", aspect, "/tmp/bench_ell")
        wall, bagi, weber = statics(ell)
        ell.advance(200)
        # alternate the two beds so that both see the same machine; best of each
        rate_s = rate_e = 0.0
        for _ in range(a.repeat):
            rate_s = max(rate_s, best_rate(sph, a.steps))
            rate_e = max(rate_e, best_rate(ell, a.steps))
        calls, its = int(ell.stats[0]), int(ell.stats[1])
        contacts = int(ell.counts[0])
        print(f"ellipsoids 1:{aspect[0]}:{aspect[1]}: at rest {r.at_rest} after {r.time:.2f} s "
              f"(wall forces / weight {wall:.6f}, Bagi RAI {bagi:.2e}, Weber RAI {weber:.2e}), "
              f"{contacts / ell.n:.2f} contacts per particle, {rate_e:.3g} particle-steps/s "
              f"against the spheres' {rate_s:.3g}: cost {rate_s / rate_e:.2f}x; narrow-phase "
              f"calls per contact-step {calls / a.steps / max(contacts, 1):.2f}, Newton "
              f"iterations per call {its / max(calls, 1):.2f}", flush=True)


if __name__ == "__main__":
    main()
