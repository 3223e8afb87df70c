"""The documentation site builds (warnings as errors, nitpicky references, the gallery executed),
and its API reference covers every public object."""

from __future__ import annotations

import importlib
import importlib.util
import json
from pathlib import Path

import pytest

from analysis.docs.api import public_modules, public_objects

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_reference_covers_every_public_object_once():
    objects = public_objects()
    documented = {(o.module, o.name) for o in objects}
    assert len(documented) == len(objects)  # each object on one page
    for mod_name in public_modules():
        mod = importlib.import_module(mod_name)
        for name in mod.__all__:
            if name == "__version__":
                continue
            hits = [o for o in objects if mod_name in o.exported_by and o.name == name]
            assert len(hits) == 1, f"{mod_name}.{name}"
            home = importlib.import_module(hits[0].module)
            assert getattr(home, name) is getattr(mod, name)


@pytest.mark.skipif(importlib.util.find_spec("sphinx_gallery") is None, reason="needs the docs extra")
def test_the_docs_build_into_a_new_folder_and_refuse_a_foreign_one(tmp_path):
    from analysis.docs.__main__ import build

    out = tmp_path / "site"
    index = build(out, quiet=True)
    assert index.is_file()
    marker = json.loads((out / ".flatctl-report.json").read_text())
    assert marker["kind"] == "docs"
    pages = {p.relative_to(out).as_posix() for p in out.rglob("*.html")}
    assert {"index.html", "api/index.html", "gallery/index.html"} <= pages
    gallery = sorted(p for p in pages if p.startswith("gallery/plot_"))
    assert len(gallery) >= 6
    drawn = [p for p in out.rglob("sphx_glr_plot_*.png") if "thumb" not in p.name]
    assert len({p.name.rsplit("_", 1)[0] for p in drawn}) >= 5  # the examples ran and drew
    from flatctl.io import ReportFolder

    ReportFolder.check(out, "docs")  # a previous docs build may be replaced (one build is enough to test)
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    from flatctl.cli.errors import BadInput

    with pytest.raises(BadInput):
        build(tmp_path / "foreign", quiet=True)
    assert (tmp_path / "foreign" / "notes.txt").read_text() == "mine"


def test_docs_help_has_no_side_effects(tmp_path):
    import subprocess
    import sys

    run = subprocess.run(
        [sys.executable, "-m", "analysis.docs", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0 and "--out" in run.stdout
