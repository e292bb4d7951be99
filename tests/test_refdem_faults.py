"""refdem's faults and misuses through the console script: one-line errors, the exit-code rule of
docs/refdem.md ("Errors and exit codes"), nothing left under an output's name, restart checks,
SIGINT / SIGTERM with a bitwise restart, and a failing rank ending an MPI job."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import stressgrid as sg
from mpirun import MPIEXEC, needs_mpi

EXE = Path(sys.executable).with_name("refdem")

# 40 spheres dropped into a small box: a few hundred steps take about a second
CASE = """
[material]
youngs_modulus = 1.0e7
poisson_ratio = 0.25
density = 2650.0
friction = 0.5
damping_ratio = 0.3

[particles]
count = 40
radius = 0.0015
seed = 4
region = { lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.04] }

[container]
lo = [0.0, 0.0, 0.0]
hi = [0.012, 0.012, 0.04]

[run]
dt = 1e-5
steps = 300
check_every = 100

[output]
dir = "out"
every = 100

[grid]
shape = [1, 1, 2]
"""

TOTAL = 5000          # the signal tests: interrupted early, restarted to TOTAL steps


def case_text(*subs):
    text = CASE
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new)
    return text


def write(path, text):
    path = Path(path)
    path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    return path


def refdem(*args, cwd=None, timeout=120, env=None):
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env=env)


def listing(root):
    """Every file under root with its size and mtime (to see that nothing appeared or changed)."""
    return {p.relative_to(root): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in Path(root).rglob("*") if p.is_file()}


def leftovers(root):
    """Temporary or partial files: hidden names (stressgrid's temporary names) or ``.part``."""
    return [p for p in Path(root).rglob("*") if p.name.startswith(".") or ".part" in p.name]


def one_line(stderr):
    assert "Traceback" not in stderr, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A finished small run: its case, its outputs and its checkpoint (step 300)."""
    d = tmp_path_factory.mktemp("faults_base")
    write(d / "case.toml", CASE)
    r = refdem("run", d / "case.toml", "--out", d / "run", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    return d


# ------------------------------------------------------------------ the table of misuses
def _case(work, *subs):
    """The case (with substitutions) as work/case.toml, named relative to work (the cwd)."""
    write(work / "case.toml", case_text(*subs))
    return "case.toml"


def _ck_edit(edit):
    """A setup that copies the base run's checkpoint into work/ck.h5 and edits it."""
    def setup(work, base):
        shutil.copy(base / "run" / "checkpoint.h5", work / "ck.h5")
        with h5py.File(work / "ck.h5", "a") as f:
            edit(f)
        return ["run", _case(work), "--restart", "ck.h5", "--out", "o"]
    return setup


def _check(*subs):
    return lambda work, base: ["check", _case(work, *subs)]


def _run(*extra):
    return lambda work, base: ["run", _case(work), *extra]


def _restart(*subs, extra=()):
    return lambda work, base: ["run", _case(work, *subs), "--restart",
                               base / "run" / "checkpoint.h5", "--out", "o", *extra]


def _del(name):
    def edit(f):
        if name in f:
            del f[name]
        else:
            del f.attrs[name]
    return edit


def _nan_x(f):
    x = f["x"][()]
    x[0, 0] = np.nan
    f["x"][...] = x


def _truncated(work, base):
    data = (base / "run" / "checkpoint.h5").read_bytes()
    write(work / "ck.h5", data[: len(data) // 3])
    return ["run", _case(work), "--restart", "ck.h5", "--out", "o"]


def _foreign(work, base):
    (work / "o").mkdir()
    write(work / "o" / "notes.txt", "mine")
    return ["run", _case(work), "--out", "o"]


def _existing(work, base):
    shutil.copytree(base / "run", work / "o")
    return ["run", _case(work), "--out", "o"]


def _out_is_file(work, base):
    write(work / "o", "a file")
    return ["run", _case(work), "--out", "o"]


def _out_dir_is_file(work, base):
    write(work / "afile", "x")
    return ["check", _case(work, ('dir = "out"', 'dir = "afile"'))]


TS = ["timestep", "--radius"]
MISUSES = [
    # (id, setup(work, base) -> argv, exit code, a fragment of the one-line message)
    ("timestep-radius-zero", lambda w, b: TS + ["0"], 2, "argument --radius: 0 is out of range"),
    ("timestep-radius-nan", lambda w, b: TS + ["nan"], 2, "--radius: nan is out of range"),
    ("timestep-radius-text", lambda w, b: TS + ["big"], 2, "'big' is not a number"),
    ("timestep-negative-modulus", lambda w, b: TS + ["1e-3", "--youngs-modulus=-4e10"], 2,
     "--youngs-modulus: -4e10 is out of range"),
    ("timestep-poisson", lambda w, b: TS + ["1e-3", "--poisson-ratio", "0.5"], 2,
     "expected a number in (-1, 0.5)"),
    ("timestep-negative-dt", lambda w, b: TS + ["1e-3", "--dt=-1e-7"], 2, "--dt"),
    ("timestep-no-radius", lambda w, b: ["timestep"], 2, "required: --radius"),
    ("unknown-command", lambda w, b: ["frobnicate"], 2, "invalid choice: 'frobnicate'"),
    ("run-unknown-flag", _run("--fast"), 2, "unrecognized arguments: --fast"),
    ("overrides-without-restart", _run("--restart-overrides"), 2,
     "--restart-overrides needs --restart"),
    ("check-missing-file", lambda w, b: ["check", "missing.toml"], 1,
     "missing.toml: no such file"),
    ("check-a-directory", lambda w, b: ["check", w], 1, "is a directory, expected a case file"),
    ("check-not-toml", lambda w, b: ["check", write(w / "c.toml", "[material\n")], 1,
     "not valid TOML"),
    ("check-binary-file", lambda w, b: ["check", write(w / "c.toml", b"\xff\xfe\x00[")], 1,
     "not UTF-8 text"),
    ("check-string-for-number", _check(("density = 2650.0", 'density = "2650"')), 1,
     "[material.density] = '2650' is a string, expected a number"),
    ("check-table-for-value", _check(("dt = 1e-5", "dt = { value = 1e-5 }")), 1,
     "[run.dt] = {'value': 1e-05} is a table, expected a number"),
    ("check-list-for-vector", _check(("lo = [0.0, 0.0, 0.0]\nhi", 'lo = "000"\nhi')), 1,
     "[container.lo] = '000' is not 3 numbers"),
    ("check-unknown-key", _check(("friction = 0.5", "friction = 0.5\ncolour = 'red'")), 1,
     "[material.colour] is not a known key"),
    ("check-unknown-section", _check(("[grid]", "[outputs]\nevery = 1\n\n[grid]")), 1,
     "[outputs] is not a known key"),
    ("check-bad-formula", _check(("shape = [1, 1, 2]", 'shape = [1, 1, 2]\nformula = "love"')),
     1, "[grid.formula] = 'love' is not a stressgrid formula, expected one of"),
    ("check-bad-grid-shape", _check(("shape = [1, 1, 2]", "shape = [2, 0, 1]")), 1,
     "[grid.shape] = [2, 0, 1]: expected 3 positive integers"),
    ("check-infinite-radius", _check(("radius = 0.0015", "radius = inf")), 1,
     "[particles.radius] = inf is out of range"),
    ("check-nan-dt", _check(("dt = 1e-5", "dt = nan")), 1, "[run.dt] = nan is not a number"),
    ("check-output-dir-is-a-file", _out_dir_is_file, 1,
     "[output.dir] = 'afile' is a file, expected a directory"),
    ("check-outside-the-container",
     _check(("region = { lo = [0.0, 0.0, 0.0]", "region = { lo = [-0.01, 0.0, 0.0]")), 1,
     "starts overlapping wall x-"),
    ("check-lattice-too-small", _check(("count = 40", "count = 4000")), 1,
     "a lattice of spacing"),
    ("run-bad-formula", lambda w, b: ["run", _case(w, ("shape = [1, 1, 2]", 'shape = [1, 1, 2]'
                                                    '\nformula = "weberr"')), "--out", "o"], 1,
     "[grid.formula] = 'weberr'"),
    ("run-out-is-a-file", _out_is_file, 1, "o: is a file, expected an output directory"),
    ("run-out-holds-other-files", _foreign, 1, "holds notes.txt, which refdem did not write"),
    ("run-outputs-exist", _existing, 1, "exists; not overwritten"),
    ("restart-missing-file", _run("--restart", "nope.h5", "--out", "o"), 1,
     "nope.h5: no such file"),
    ("restart-a-directory", _run("--restart", ".", "--out", "o"), 1,
     "is a directory, expected a checkp"),
    ("restart-not-hdf5", lambda w, b: _run("--restart", write(w / "ck.h5", "not hdf5\n"),
                                           "--out", "o")(w, b), 1,
     "not a readable HDF5 file (file signature not found)"),
    ("restart-truncated", _truncated, 1, "not a readable HDF5 file (truncated file"),
    ("restart-stressgrid-file", lambda w, b: _run("--restart", b / "run" / "final.h5", "--out",
                                                  "o")(w, b), 1,
     "final.h5: not a refdem checkpoint (format attribute 'stressgrid')"),
    ("restart-missing-dataset", _ck_edit(_del("x")), 1,
     "ck.h5: incomplete checkpoint: dataset 'x' is missing"),
    ("restart-missing-attribute", _ck_edit(_del("step")), 1,
     "ck.h5: incomplete checkpoint: attribute 'step' is missing"),
    ("restart-non-finite", _ck_edit(_nan_x), 1, "dataset 'x' holds non-finite values"),
    ("restart-count-mismatch", _restart(("count = 40", "count = 30")), 1,
     "holds 40 particles, but case.toml has [particles] count = 30"),
    ("restart-count-mismatch-overrides",
     _restart(("count = 40", "count = 30"), extra=["--restart-overrides"]), 1,
     "holds 40 particles"),
    ("restart-shape-mismatch-overrides",
     _restart(("seed = 4", 'seed = 4\nshape = "ellipsoid"\naspect = [0.8, 0.6]'),
              extra=["--restart-overrides"]), 1, "holds spheres, but case.toml has"),
    ("restart-material-mismatch", _restart(("youngs_modulus = 1.0e7", "youngs_modulus = 2.0e7")),
     1, "another [material] than case.toml: youngs_modulus = 10000000.0 (case: 20000000.0)"),
    ("restart-radius-mismatch", _restart(("radius = 0.0015", "radius = 0.0014")), 1,
     "particle 1 has radius 0.0015 m, but case.toml's [particles] give 0.0014 m (40 of 40"),
]


@pytest.fixture(scope="module")
def misuses(base, tmp_path_factory):
    """Every misuse of the table run once, on all cores at a time (each in its own directory):
    id -> (completed process, listing before, listing after, leftovers)."""
    from concurrent.futures import ThreadPoolExecutor

    runs = {}
    for name, setup, _, _ in MISUSES:
        work = tmp_path_factory.mktemp(f"misuse-{name}")
        runs[name] = (work, setup(work, base), listing(work))
    base_before = listing(base)
    with ThreadPoolExecutor(max_workers=max(os.cpu_count() or 1, 2)) as pool:
        done = dict(zip(runs, pool.map(lambda w: refdem(*w[1], cwd=w[0]), runs.values())))
    assert listing(base) == base_before and not leftovers(base)     # base is only read
    return {name: (done[name], before, listing(work), leftovers(work))
            for name, (work, _, before) in runs.items()}


@pytest.mark.parametrize("name, code, fragment", [(m[0], m[2], m[3]) for m in MISUSES],
                         ids=[m[0] for m in MISUSES])
def test_a_misuse_is_one_line_and_its_exit_code(name, code, fragment, misuses):
    r, before, after, left = misuses[name]
    line = one_line(r.stderr)
    assert r.returncode == code, (r.returncode, r.stderr)
    assert line.startswith("refdem: error: "), line
    assert fragment in line, line
    # nothing written: no new or changed file, no temporary or partial file left
    assert after == before
    assert not left


def test_every_misuse_of_the_issue_is_in_the_table():
    assert len(MISUSES) >= 20
    codes = {code for _, _, code, _ in MISUSES}
    assert codes == {1, 2}


# ------------------------------------------------------------------ bugs, failed runs, writes
INJECT = """
import os
if os.environ.get("REFDEM_TEST_FAULT") and os.environ.get("PMI_RANK", "1") == "1":
    import refdem.neighbours as _n

    def _fault(self, *args, **kwargs):
        raise {exc}("injected fault")

    _n.PairList.build = _fault
"""


def inject(tmp_path, exc="RuntimeError"):
    """An environment whose Python raises ``exc`` on rank 1 (or the only rank) when refdem builds
    its pair list: a test-only ``sitecustomize`` on PYTHONPATH, nothing in refdem itself."""
    d = tmp_path / f"inject_{exc}"
    d.mkdir()
    write(d / "sitecustomize.py", INJECT.format(exc=exc))
    env = dict(os.environ, REFDEM_TEST_FAULT="1")
    env["PYTHONPATH"] = os.pathsep.join([str(d)] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def test_an_unexpected_exception_is_one_line_and_exit_1(tmp_path):
    case = write(tmp_path / "case.toml", CASE)
    env = inject(tmp_path)
    r = refdem("run", case, "--out", tmp_path / "o", "--quiet", env=env)
    assert r.returncode == 1
    assert one_line(r.stderr) == ("refdem: internal error: RuntimeError: injected fault (run "
                                  "with --debug for the traceback)")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    r = refdem("--debug", "run", case, "--out", tmp_path / "o", "--quiet", env=env)
    assert r.returncode == 1 and "Traceback" in r.stderr and "injected fault" in r.stderr


def test_a_failed_run_exits_1_with_the_last_good_state(tmp_path):
    case = write(tmp_path / "case.toml", case_text(
        ("hi = [0.012, 0.012, 0.04]\n\n[run]", 'hi = [0.012, 0.012, 0.04]\nwalls = ["z-"]\n\n'
                                                "[run]"),
        ("seed = 4", "seed = 4\ninitial_speed = 5.0"), ("steps = 300", "steps = 5000\n"
                                                         "gravity = [0.0, 0.0, 0.0]")))
    r = refdem("run", case, "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 1
    line = one_line(r.stderr)
    assert line.startswith("refdem: error: step ") and "left the domain" in line
    assert "the last good state was written" in line
    assert sg.read(tmp_path / "o" / "final.h5").n_particles == 40
    assert not leftovers(tmp_path)


def test_outputs_are_published_only_when_complete(base, tmp_path, monkeypatch):
    import refdem
    from stressgrid.output.files import OutputExistsError

    sim = refdem.Simulation.from_config(base / "case.toml", progress=False)
    path = sim.write_data_file(tmp_path / "state.data")
    first = path.read_bytes()
    with pytest.raises(OutputExistsError):
        sim.write_data_file(path)
    assert path.read_bytes() == first
    with pytest.raises(OutputExistsError):
        sim.save_checkpoint(base / "run" / "checkpoint.h5")
    # a write that fails half way leaves nothing under the final name, and no temporary file
    def half_written(p, *args, **kwargs):
        Path(p).write_bytes(b"half a file")
        raise OSError(28, "No space left on device", str(p))

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as m:
        m.setattr(h5py, "File", half_written)
        with pytest.raises((OSError, ValueError), match="No space left"):
            sim.save_checkpoint(tmp_path / "ck.h5")
    assert not (tmp_path / "ck.h5").exists()
    with monkeypatch.context() as m:
        m.setattr(refdem.writers.csv, "DictWriter", disk_full)
        with pytest.raises((OSError, ValueError), match="No space left"):
            refdem.writers.write_csv(tmp_path / "energy.csv", [{"a": 1}])
    assert not (tmp_path / "energy.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.data"]
    assert not leftovers(tmp_path)


def test_restart_overrides_runs_the_checkpoints_particles_with_the_cases_material(base, tmp_path):
    case = write(tmp_path / "case.toml", case_text(("density = 2650.0", "density = 2000.0"),
                                                   ("radius = 0.0015", "radius = 0.0014"),
                                                   ("steps = 300", "steps = 400")))
    ck = base / "run" / "checkpoint.h5"
    r = refdem("run", case, "--restart", ck, "--out", tmp_path / "o", "--quiet")
    assert r.returncode == 1 and "another [material]" in one_line(r.stderr)
    assert "density = 2650.0 (case: 2000.0)" in r.stderr and "--restart-overrides" in r.stderr
    r = refdem("run", case, "--restart", ck, "--restart-overrides", "--out", tmp_path / "o",
               "--quiet")
    assert r.returncode == 0, r.stderr
    snap = sg.read(tmp_path / "o" / "final.h5")
    assert snap.meta["step"] == 400
    np.testing.assert_array_equal(snap.semi, 0.0015)               # the checkpoint's particles
    np.testing.assert_allclose(snap.mass, 2000.0 * 4 / 3 * np.pi * 0.0015 ** 3, rtol=1e-12)


# ------------------------------------------------------------------ signals
LONG = [("steps = 300", "steps = 2000000"),
        ("\nevery = 100\n", "\nevery = 500\ncheckpoint_every = 1000\n")]


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The uninterrupted run of TOTAL steps that every restart must equal bitwise."""
    d = tmp_path_factory.mktemp("faults_straight")
    case = write(d / "total.toml", case_text(*LONG).replace("steps = 2000000",
                                                            f"steps = {TOTAL}"))
    r = refdem("run", case, "--out", d / "out", "--quiet")
    assert r.returncode == 0, r.stderr
    return case, sg.read(d / "out" / "final.h5")


def interrupt(cmd, out, sig, timeout=60):
    """Start a long run, send ``sig`` once its first checkpoint exists (step 1000: the run loop
    is going), and return the finished process and its stderr."""
    p = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    start = time.monotonic()
    while not (out / "checkpoint.h5").exists():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - start < timeout, "the run did not reach step 1000"
        time.sleep(0.02)
    p.send_signal(sig)
    _, err = p.communicate(timeout=timeout)
    return p, err


def check_interrupted(p, err, sig, out, straight, tmp_path):
    code = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    assert p.returncode == code, err
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("refdem:")]
    assert len(lines) == 1, err
    m = re.fullmatch(r"refdem: interrupted at step (\d+) \(t = (\S+) s\); checkpoint written to "
                     r"(.+)", lines[0])
    assert m, lines[0]
    step = int(m[1])
    assert Path(m[3]) == out / "checkpoint.h5"
    assert 1000 <= step < TOTAL and step % 100 == 0
    assert float(m[2]) == pytest.approx(step * 1e-5)
    # a complete checkpoint of that step, a closed frames file with every frame up to it
    with h5py.File(out / "checkpoint.h5") as f:
        assert int(f.attrs["step"]) == step
    with sg.open(out / "frames.h5") as frames:
        steps = [snap.meta["step"] for snap in frames]
    assert steps == list(range(500, step + 1, 500))
    assert sorted(q.name for q in out.iterdir()) == ["checkpoint.h5", "frames.h5"]
    # the restart continues bitwise as the uninterrupted run
    case, ref = straight
    again = tmp_path / "again"
    r = refdem("run", case, "--restart", out / "checkpoint.h5", "--out", again, "--quiet")
    assert r.returncode == 0, r.stderr
    got = sg.read(again / "final.h5")
    assert got.meta["step"] == ref.meta["step"] == TOTAL
    np.testing.assert_array_equal(np.c_[got.x], np.c_[ref.x])
    np.testing.assert_array_equal(got.v, ref.v)
    np.testing.assert_array_equal(got.w, ref.w)
    return step


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_at_a_checkpoint_and_the_restart_is_bitwise(sig, straight, tmp_path):
    case = write(tmp_path / "long.toml", case_text(*LONG))
    out = tmp_path / "out"
    p, err = interrupt([EXE, "run", case, "--out", out, "--quiet"], out, sig)
    check_interrupted(p, err, sig, out, straight, tmp_path)


@needs_mpi
def test_a_signal_under_mpi_stops_every_rank_at_one_step(straight, tmp_path):
    case = write(tmp_path / "long.toml", case_text(*LONG))
    out = tmp_path / "out"
    # mpiexec forwards SIGINT to every rank; they get it at different moments and agree
    p, err = interrupt([MPIEXEC, "-n", "2", EXE, "run", case, "--out", out, "--quiet"], out,
                       signal.SIGINT)
    err = "\n".join(ln for ln in err.splitlines() if not ln.startswith("[mpiexec@"))
    check_interrupted(p, err, signal.SIGINT, out, straight, tmp_path)


# ------------------------------------------------------------------ a failing rank under MPI
def mpi_pair(a, b, argv, mpi4py, env=None, timeout=10):
    """Two ranks, rank 0 working in directory a and rank 1 in b (a real per-rank difference of
    the files a relative path names); must end within ``timeout`` seconds."""
    exe = [sys.executable, "-m", "mpi4py", "-m", "refdem"] if mpi4py else [str(EXE)]
    cmd = [str(MPIEXEC), "-n", "1", "-wdir", str(a), *exe, *argv, ":",
           "-n", "1", "-wdir", str(b), *exe, *argv]
    start = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    return r, time.monotonic() - start


def refdem_lines(stderr):
    assert "Traceback" not in stderr, stderr
    return [ln for ln in stderr.splitlines() if ln.startswith("refdem:")]


@pytest.fixture(scope="module")
def other_checkpoint(tmp_path_factory):
    """A valid checkpoint of the same case at another step (200, not 300)."""
    d = tmp_path_factory.mktemp("faults_other")
    case = write(d / "other.toml", CASE.replace("steps = 300", "steps = 200"))
    r = refdem("run", case, "--out", d / "other", "--quiet")
    assert r.returncode == 0, r.stderr
    return d / "other" / "checkpoint.h5"


@needs_mpi
@pytest.mark.parametrize("fault, mpi4py", [("truncated", False), ("truncated", True),
                                           ("another-run", False)],
                         ids=["truncated-refdem", "truncated-python-m-mpi4py",
                              "another-run-refdem"])
def test_a_checkpoint_one_rank_cannot_read_ends_the_job(fault, mpi4py, base, other_checkpoint,
                                                        tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    good = base / "run" / "checkpoint.h5"
    shutil.copy(good, a / "checkpoint.h5")
    if fault == "truncated":
        write(b / "checkpoint.h5", good.read_bytes()[:2000])
        reason = "checkpoint.h5: not a readable HDF5 file (truncated file"
    else:                     # a valid checkpoint of the same case, at another step
        shutil.copy(other_checkpoint, b / "checkpoint.h5")
        reason = "checkpoint.h5: rank 1 read another checkpoint than rank 0"
    case = write(tmp_path / "case.toml", CASE)
    r, took = mpi_pair(a, b, ["run", case, "--restart", "checkpoint.h5", "--out",
                              tmp_path / "out", "--quiet"], mpi4py)
    assert r.returncode == 1, r.stderr
    lines = refdem_lines(r.stderr)
    assert len(lines) == 1 and reason in lines[0], r.stderr
    if fault == "truncated":
        assert lines[0].endswith("(on rank 1 of 2)")
    assert not (tmp_path / "out").exists()
    assert took < 10


INTERNAL = ("refdem: internal error: RuntimeError: injected fault (rank 1 of 2; run with --debug "
            "for the traceback)")
MEMORY = "refdem: error: out of memory (injected fault), expected a case that fits (rank 1 of 2)"


@needs_mpi
@pytest.mark.parametrize("exc, message, mpi4py", [
    ("RuntimeError", INTERNAL, False), ("RuntimeError", INTERNAL, True),
    ("MemoryError", MEMORY, False)],
    ids=["bug-refdem", "bug-python-m-mpi4py", "memory-refdem"])
def test_an_exception_on_one_rank_aborts_every_rank(exc, message, mpi4py, tmp_path):
    # rank 1 fails while rank 0 goes on into the first exchange, waiting for it
    case = write(tmp_path / "case.toml", CASE)
    r, took = mpi_pair(tmp_path, tmp_path, ["run", case, "--out", tmp_path / "out", "--quiet"],
                       mpi4py, env=inject(tmp_path, exc))
    assert r.returncode == 1, r.stderr
    assert refdem_lines(r.stderr) == [message], r.stderr
    assert took < 10
