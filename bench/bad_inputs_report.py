"""The outcomes of the bad-input corpus (tests/bad_inputs.py) for a checkout of stressgrid.

Run by hand:
    .venv/bin/python bench/bad_inputs_report.py                   # this checkout
    .venv/bin/python bench/bad_inputs_report.py --src /tmp/old/src --label before

Every case runs as ``python -m stressgrid ...`` with ``PYTHONPATH=SRC`` (so an older checkout can
be measured against the same corpus) and is classed as:

- clean: the expected exit code and one ``stressgrid: error:`` line holding the fragment (or
  exit 0 where 0 is right);
- traceback: a Python traceback (or an "internal error" line) on stderr;
- silent: exit 0 where the input is bad (a result printed or written from bad data);
- corrupt: a file the user had changed, or an output left that must not be;
- hang: no exit within 60 s;
- refused: a valid input or call refused;
- other: an error, but not the one expected (exit code or message off the table).

Prints a table and writes it as JSON to ``--json`` (default docs/results/bad_inputs_<label>.json).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import bad_inputs  # noqa: E402


def classify(case, proc):
    if proc is None:
        return "hang"
    err = proc.stderr.decode(errors="replace")
    if "Traceback" in err or "internal error" in err:
        return "traceback"
    for path, data in case.untouched.items():
        if not Path(path).exists() or Path(path).read_bytes() != data:
            return "corrupt"
    if any(Path(p).exists() for p in case.absent):
        return "corrupt"
    if proc.returncode == 0 and case.code != 0:
        return "silent"
    if case.code == 0 and proc.returncode != 0:
        return "refused"
    if proc.returncode != case.code:
        return "other"
    if case.code != 0:
        lines = [ln for ln in err.splitlines() if ln.startswith("stressgrid: error:")]
        if len(lines) != 1 or case.fragment.lower() not in lines[0].lower():
            return "other"
    elif case.stdout and case.stdout not in proc.stdout.decode(errors="replace"):
        return "silent"
    return "clean"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", default=str(ROOT / "src"), help="the src/ of the checkout to run")
    ap.add_argument("--label", default="now")
    ap.add_argument("--json", help="where to write the outcomes")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": args.src, "MPLBACKEND": "Agg",
           "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"}
    with tempfile.TemporaryDirectory() as d:
        cases = bad_inputs.build(Path(d))

        def run(case):
            try:
                return subprocess.run([sys.executable, "-m", "stressgrid", *case.argv],
                                      capture_output=True, timeout=60, env=env, cwd=d)
            except subprocess.TimeoutExpired:
                return None

        with ThreadPoolExecutor(max_workers=2) as pool:
            procs = list(pool.map(run, cases))
        outcome = {c.id: classify(c, p) for c, p in zip(cases, procs)}
    counts = Counter(outcome.values())
    print(f"{args.label}: {len(outcome)} cases")
    for kind in ("clean", "traceback", "silent", "corrupt", "hang", "refused", "other"):
        print(f"  {kind:10} {counts.get(kind, 0)}")
    for cid, kind in sorted(outcome.items()):
        if kind != "clean":
            print(f"    {kind:10} {cid}")
    out = Path(args.json or ROOT / "docs" / "results" / f"bad_inputs_{args.label}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"label": args.label, "src": args.src, "cases": len(outcome),
                               "counts": dict(counts), "outcomes": outcome}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
