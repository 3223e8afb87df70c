"""Every public object has a numpydoc docstring: a summary, Parameters for every argument, Returns
(or Yields) when it returns a value, and a unit in brackets (``[m]``, ``[rad/s]``, ``[-]``) for every
numeric parameter or return value.

The public objects are those of the API reference (:func:`analysis.docs.api.public_objects`: the
``__all__`` of every public module).  Every one of them passes: there is no list of exceptions,
and a new public object must pass too.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import re
import warnings

import pytest

pytest.importorskip("numpydoc", reason="needs the docs extra")

from numpydoc.docscrape import ClassDoc, FunctionDoc  # noqa: E402
from numpydoc.validate import validate  # noqa: E402

from analysis.docs.api import ApiObject, public_objects  # noqa: E402

#: numpydoc's checks that hold for every public object (numpydoc.validate error codes).
CODES = {
    "GL08": "no docstring",
    "PR01": "parameters not documented",
    "PR02": "documented parameters that do not exist",
    "RT01": "no Returns section",
}
#: A type that names a real number or an array of them: its value has a unit.
NUMERIC = re.compile(r"\b(float|ndarray|array_like|array)\b")
#: ... unless it is an array of integers, booleans or strings (codes, flags, names: no unit).
NOT_REAL = re.compile(r"\b(u?int\d*|bool|str|object|VehicleStatus|ControllerStatus)\b")
UNIT = re.compile(r"\[(?![^\]]*\w\.\w+\()[^\]=]+\]")  # a bracketed unit, not code ("[2 H.ravel(), a]")


def callables() -> list[ApiObject]:
    return [o for o in public_objects() if o.kind != "data"]


def _obj(o: ApiObject):
    return getattr(importlib.import_module(o.module), o.name)


def problems(o: ApiObject) -> list[str]:
    """What the docstring of ``o`` lacks (empty: it passes)."""
    obj = _obj(o)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        report = validate(o.target)
        doc = ClassDoc(obj) if inspect.isclass(obj) else FunctionDoc(obj)
    codes = {code for code, _ in report["errors"] if code in CODES}
    if inspect.isclass(obj) and (issubclass(obj, enum.Enum) or issubclass(obj, BaseException)):
        codes -= {"PR01", "PR02"}  # an enum's members and an exception's message are not parameters
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and "PR01" in codes:
        documented = {n.strip() for p in [*doc["Parameters"], *doc["Attributes"]] for n in p.name.split(",")}
        if all(f.name in documented for f in dataclasses.fields(obj) if f.init and not f.name.startswith("_")):
            codes.discard("PR01")  # a frozen dataclass documents its fields as Attributes
    out = [CODES[c] for c in sorted(codes)]
    entries = [*doc["Parameters"], *doc["Attributes"], *doc["Returns"], *doc["Yields"]]
    for p in entries:
        typ = p.type or ""
        real = NUMERIC.search(typ) and ("float" in typ or not NOT_REAL.search(typ))
        if real and not (UNIT.search(typ) or UNIT.search(" ".join(p.desc))):
            out.append(f"no unit for {p.name or p.type}")
    return out


@pytest.mark.parametrize("o", callables(), ids=lambda o: o.target)
def test_public_object_has_a_numpydoc_docstring_with_units(o):
    found = problems(o)
    assert not found, f"{o.target}: " + "; ".join(found)


def _no_units(duration, omega):
    """Fly for a while.

    Parameters
    ----------
    duration : float
        How long.
    """
    return duration * omega


def _documented(duration: float) -> float:
    """Twice the duration.

    Parameters
    ----------
    duration : float
        Flight time [s].

    Returns
    -------
    float
        Twice ``duration`` [s].
    """
    return 2.0 * duration


def test_the_check_finds_what_a_docstring_lacks():
    """The checker is not vacuous: missing parameters, Returns and units are found."""
    bad = problems(ApiObject("_no_units", __name__, "function", (__name__,)))
    assert {"parameters not documented", "no Returns section", "no unit for duration"} <= set(bad)
    assert problems(ApiObject("_documented", __name__, "function", (__name__,))) == []
