"""Sphinx configuration of flatctl's documentation site (built by ``python -m analysis.docs --out DIR``).

Warnings are errors and references are nitpicky: every reference into flatctl must resolve.
References to other projects are not checked (the build is offline: no intersphinx).
"""

from __future__ import annotations

import os
import re

import flatctl

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

project = "flatctl"
author = "the flatctl developers"
copyright = "2026, the flatctl developers (BSD-3-Clause)"
release = version = flatctl.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

html_theme = "furo"
html_title = f"flatctl {release}"
html_static_path: list[str] = []
exclude_patterns = ["_build", "__init__.py", "__main__.py", "api.py", "examples/README.rst"]
templates_path: list[str] = []
source_suffix = {".rst": "restructuredtext"}
root_doc = "index"
default_role = "code"

# autodoc: signatures without type hints (the docstrings' Parameters give types and units)
autodoc_typehints = "none"
autodoc_member_order = "bysource"
autodoc_default_options = {"exclude-members": "__init__, __new__, __post_init__"}
autoclass_content = "class"

# numpydoc: no autosummary tables of members (autodoc documents them once)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True

nitpicky = True
# numpydoc turns a References section into citations; they are a bibliography, not cited in the text
suppress_warnings = ["ref.citation"]
# the build is offline (no intersphinx): references to Python's and other projects' objects are
# not checked; every reference into flatctl is
_EXTERNAL = (
    r"(builtins|numpy|np|matplotlib|mpl_toolkits|control|casadi|ca|scipy|dask|distributed|click|rich|mujoco|"
    r"sympy|numba|pathlib|collections|typing|enum|dataclasses|contextlib|abc|concurrent|os|io|argparse|"
    r"tomllib|json|csv)(\..*)?"
)
nitpick_ignore_regex = [
    (r"py:.*", r"flatctl(\..*)?\._\w+"),  # private names (a private base class shown by show-inheritance)
    (r"py:class", r"flatctl\.controllers\.base\.StatelessController"),  # base of Mellinger and Lee, not exported
    (r"py:.*", _EXTERNAL),
    (
        r"py:.*",
        r"(int|float|str|bool|bytes|complex|tuple|list|dict|set|frozenset|object|type|None|callable|"
        r"Exception|ValueError|RuntimeError|TypeError|KeyError|OSError|ImportError|Path|ndarray|Enum|IntEnum|"
        r"ABC|Iterator|Callable|Sequence|Mapping)",
    ),
]

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "reset_modules": ("matplotlib",),
    "matplotlib_animations": False,
    "show_memory": False,
    "image_scrapers": ("matplotlib",),
    "line_numbers": False,
    "min_reported_time": 1e9,  # no timings on the pages
    "write_computation_times": False,
}


def _resolve_alias(app, env, node, contnode):
    """A reference to a public object through a package that re-exports it resolves to its page."""
    if node.get("refdomain") != "py":
        return None
    from analysis.docs.api import public_objects, resolve_alias

    if not hasattr(env, "_flatctl_documented"):
        env._flatctl_documented = {o.target: o for o in public_objects()}
    documented = env._flatctl_documented
    target = node.get("reftarget", "").lstrip("~.")
    module = node.get("py:module") or ""
    klass = node.get("py:class") or ""
    candidates = []
    if target.startswith("flatctl"):
        candidates.append(resolve_alias(target, documented))
    else:
        if klass:
            candidates.append(resolve_alias(f"{module}.{klass}.{target}", documented))
        candidates.append(resolve_alias(f"{module}.{target}", documented) if module.startswith("flatctl") else None)
        head, _, rest = target.partition(".")  # a unique public name: ``VehicleStatus``, ``SnapLaw.PAPER``
        hits = [o for o in documented.values() if o.name == head]
        if len(hits) == 1:
            candidates.append(hits[0].target + (f".{rest}" if rest else ""))
    # a relative name (``.polynomial.cost_matrix``): against the current module and its parents
    if node.get("reftarget", "").startswith(".") and module.startswith("flatctl"):
        parts = module.split(".")
        candidates += [".".join(parts[:k]) + "." + target for k in range(len(parts), 0, -1)]
    # a field of a documented class (listed in its Attributes section, not an object of its own):
    # the reference goes to the class
    for cand in [c for c in candidates if c] + ([target] if target.startswith("flatctl") else []):
        head, _, field = cand.rpartition(".")
        owner = documented.get(head) or (documented.get(resolve_alias(head, documented) or ""))
        if owner is not None and owner.kind == "class":
            import importlib

            cls = getattr(importlib.import_module(owner.module), owner.name)
            if field in getattr(cls, "__dataclass_fields__", {}) or hasattr(cls, field):
                candidates.append(owner.target)
    domain = env.get_domain("py")
    for canonical in candidates:
        if canonical is None or canonical == node.get("reftarget"):
            continue
        for reftype in dict.fromkeys((node["reftype"], "obj", "class")):
            new = node.deepcopy()
            new["reftarget"] = canonical
            found = domain.resolve_xref(env, node.get("refdoc"), app.builder, reftype, canonical, new, contnode)
            if found is not None:
                return found
    return None


_LITERAL = re.compile(r"(``.*?``|`[^`]*`)")


def _plain_bars(app, what, name, obj, options, lines):
    """flatctl's docstrings write norms as plain text (``|r - r_T|``), which reST would read as a
    substitution: escape the bars outside literals (lines of a reST table are left alone)."""
    if any(line.lstrip().startswith(("+-", "+=")) for line in lines):
        return  # a grid table: its bars are markup
    for k, line in enumerate(lines):
        if "|" not in line:
            continue
        parts = _LITERAL.split(line)
        lines[k] = "".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", _plain_bars, priority=100)
    app.connect("missing-reference", _resolve_alias)
