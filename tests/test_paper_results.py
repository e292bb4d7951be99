"""The paper study's committed results (examples/paper/results/) and docs/reproduction.md: the
page is exactly the render of its template from those files, and every case they come from is
the case examples/paper/study.py defines today (by the sha256 of its case file)."""

import hashlib
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _study():
    spec = importlib.util.spec_from_file_location("paper_study_results",
                                                  ROOT / "examples" / "paper" / "study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_page_is_the_render_of_the_committed_results():
    study = _study()
    assert study.render_doc() == (ROOT / "docs" / "reproduction.md").read_text()


def test_the_results_are_of_the_cases_the_study_defines():
    study = _study()
    prov = json.loads((study.RESULTS / "provenance.json").read_text())
    cases = study.cases()
    assert prov["cases"] and prov["engine"]["commit"]
    for name, c in prov["cases"].items():
        assert hashlib.sha256(cases[name].encode()).hexdigest() == c["sha256"], name
