"""Every bad input and misuse of the corpus (tests/bad_inputs.py), through the console script:
the exit code of the table, one error line holding the expected fragment, never a traceback or
an internal error, and nothing the user had changed or left half-written."""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import bad_inputs

pytestmark = pytest.mark.slow  # more than about 5 s (make test-fast leaves it out)

EXE = str(Path(sys.executable).with_name("stressgrid"))
ENV = {**os.environ, "MPLBACKEND": "Agg", "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Build the corpus and run every case (two at a time: the machine has two cores)."""
    root = tmp_path_factory.mktemp("corpus")
    cases = bad_inputs.build(root)

    def run(case):
        proc = subprocess.run([EXE, *case.argv], capture_output=True, timeout=120, env=ENV,
                              input=case.stdin)
        return case.id, proc

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = dict(pool.map(run, [c for c in cases if c.subprocess]))
    return root, {c.id: c for c in cases}, results


def _in_process(case):
    """Run ``stressgrid.cli.main`` here, as the console script would, capturing stderr."""
    import contextlib
    import io

    from stressgrid.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(case.argv)
        except SystemExit as exc:
            code = exc.code
    return subprocess.CompletedProcess(case.argv, code, out.getvalue().encode(),
                                       err.getvalue().encode())


def _ids():
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return [c.id for c in bad_inputs.build(Path(d))]


CASE_IDS = _ids()


def test_corpus_size():
    assert len(CASE_IDS) >= 80
    assert len(set(CASE_IDS)) == len(CASE_IDS)


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_case(corpus, case_id):
    root, cases, results = corpus
    case = cases[case_id]
    proc = results[case_id] if case.subprocess else _in_process(case)
    err = proc.stderr.decode(errors="replace")
    assert "Traceback" not in err, err
    assert "internal error" not in err, err
    assert proc.returncode == case.code, f"exit {proc.returncode}, expected {case.code}: {err}"
    if case.code != 0:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith("stressgrid: error:")]
        assert len(errors) == 1, err
        assert case.fragment.lower() in errors[0].lower(), err
    assert case.stdout in proc.stdout.decode(errors="replace")
    for path, data in case.untouched.items():
        assert Path(path).read_bytes() == data, f"{path} was changed"
    for path in case.absent:
        assert not Path(path).exists(), f"{path} was written"


def test_no_temporary_files_left(corpus):
    root, cases, results = corpus
    left = [p for p in root.rglob("*") if p.name.startswith(".") and ".tmp" in p.name]
    assert not left, left


def test_closed_pipe_is_quiet():
    """``stressgrid info ... | head -1``: the reader goes away; no BrokenPipe traceback."""
    cmd = (f"{EXE} formats | head -c 10 > /dev/null; "
           f"{EXE} info {bad_inputs.BED / 'particles.csv'} {bad_inputs.BED / 'contacts.csv'} "
           f"| head -1")
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True,
                          timeout=60, env=ENV)
    assert proc.stdout.decode().startswith("format")
    assert proc.stderr == b"", proc.stderr
    assert proc.returncode == 0
