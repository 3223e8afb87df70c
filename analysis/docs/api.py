"""The API reference, generated from ``__all__``: every public object of flatctl, documented once.

A public module is a module of flatctl with no ``_``-prefixed component and an ``__all__``
(the command line's implementation, ``flatctl.cli``, is documented by the CLI page instead).
Each object is documented on the page of the module that defines it (its ``__module__``, or for
data the deepest public module exporting it); the packages re-export most of them, and a
reference through a package (``flatctl.vehicle.QuadParams``) resolves to that page
(:func:`resolve_alias`).
"""

from __future__ import annotations

import enum
import importlib
import inspect
import pkgutil
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ApiObject", "public_modules", "public_objects", "resolve_alias", "write_pages"]

#: Module prefixes left out of the API reference (documented on the CLI page).
EXCLUDED = ("flatctl.cli",)


@dataclass(frozen=True)
class ApiObject:
    """One public object and where the reference documents it.

    Attributes
    ----------
    name : str
        Its name in ``__all__``.
    module : str
        The module whose page documents it.
    kind : str
        ``"class"``, ``"function"`` or ``"data"``.
    exported_by : tuple of str
        Every public module whose ``__all__`` lists it.
    """

    name: str
    module: str
    kind: str
    exported_by: tuple[str, ...]

    @property
    def target(self) -> str:
        """The documented dotted name."""
        return f"{self.module}.{self.name}"


def _public(name: str) -> bool:
    return not any(part.startswith("_") for part in name.split(".")) and not name.startswith(EXCLUDED)


def public_modules() -> list[str]:
    """Every public module of flatctl (dotted names, sorted), ``flatctl`` first.

    Returns
    -------
    list of str
    """
    import flatctl

    names = ["flatctl"]
    for info in pkgutil.walk_packages(flatctl.__path__, "flatctl."):
        if _public(info.name) and getattr(importlib.import_module(info.name), "__all__", None):
            names.append(info.name)
    return names


def public_objects() -> list[ApiObject]:
    """Every object in the ``__all__`` of a public module, once, with the module that documents it.

    Returns
    -------
    list of ApiObject
        Sorted by documenting module and name.
    """
    found: dict[object, dict] = {}
    order: list[object] = []
    for mod_name in public_modules():
        mod = importlib.import_module(mod_name)
        for name in mod.__all__:
            if name == "__version__":
                continue
            obj = getattr(mod, name)
            is_code = inspect.isclass(obj) or inspect.isfunction(obj)
            key = (obj.__module__, obj.__qualname__) if is_code else (id(obj), name)
            if key not in found:
                kind = "class" if inspect.isclass(obj) else "function" if is_code else "data"
                found[key] = {"name": name, "obj": obj, "kind": kind, "by": []}
                order.append(key)
            found[key]["by"].append(mod_name)
    out = []
    for key in order:
        f = found[key]
        by = tuple(f["by"])
        home = getattr(f["obj"], "__module__", None) if f["kind"] != "data" else None
        if home not in by:  # data, or defined in a private module: the deepest public exporter
            home = max(by, key=lambda m: m.count("."))
        out.append(ApiObject(f["name"], home, f["kind"], by))
    return sorted(out, key=lambda o: (o.module, o.name))


def resolve_alias(target: str, documented: dict[str, ApiObject]) -> str | None:
    """The documented name of ``target`` when it names a public object through another module.

    Parameters
    ----------
    target : str
        A dotted name from a cross-reference (e.g. ``flatctl.vehicle.QuadParams``).
    documented : dict
        Documented dotted name -> :class:`ApiObject`.

    Returns
    -------
    str or None
        The documented dotted name, or None if ``target`` is not an alias of one.
    """
    if target in documented:
        return target
    for obj in documented.values():
        if any(f"{m}.{obj.name}" == target for m in obj.exported_by):
            return obj.target
    # an attribute or method through an alias: flatctl.vehicle.QuadParams.replace
    head, _, tail = target.rpartition(".")
    if head and head != target:
        base = resolve_alias(head, documented) if head.startswith("flatctl") else None
        if base is not None:
            return f"{base}.{tail}"
    return None


_DIRECTIVE = {"class": "autoclass", "function": "autofunction", "data": "autodata"}


def _has_comment_doc(o: ApiObject) -> bool:
    """The value has a ``#:`` comment in the module that documents it (autodoc shows that)."""
    from sphinx.pycode import ModuleAnalyzer

    try:
        return ("", o.name) in ModuleAnalyzer.for_module(o.module).find_attr_docs()
    except Exception:  # no source
        return False


def _instance_without_doc(value: object) -> bool:
    """A module-level value whose docstring is only its class's (a dataclass or enum instance)."""
    cls = type(value)
    return cls.__module__.startswith("flatctl") and getattr(value, "__doc__", None) == cls.__doc__


def write_pages(folder: Path) -> list[str]:
    """Write ``index.rst`` and one page per documenting module into ``folder``.

    Parameters
    ----------
    folder : Path
        The ``api/`` folder of the (copied) Sphinx source.

    Returns
    -------
    list of str
        The documented dotted names.
    """
    folder.mkdir(parents=True, exist_ok=True)
    objects = public_objects()
    classes = {}
    for o in objects:
        if o.kind == "class":
            classes[getattr(importlib.import_module(o.module), o.name)] = o.target
    by_module: dict[str, list[ApiObject]] = {}
    for o in objects:
        by_module.setdefault(o.module, []).append(o)
    pages = []
    for mod_name in public_modules():
        objs = by_module.get(mod_name, [])
        pages.append(mod_name)
        lines = [f"``{mod_name}``", "=" * (len(mod_name) + 4), "", f".. automodule:: {mod_name}", "   :no-members:", ""]
        if objs:
            lines += [".. currentmodule:: " + mod_name, ""]
            aliases = sorted({m for o in objs for m in o.exported_by if m != mod_name})
            if aliases:
                lines += ["Also exported by " + ", ".join(f"``{m}``" for m in aliases) + ".", ""]
        for o in objs:
            value = getattr(importlib.import_module(o.module), o.name)
            if o.kind == "data" and _instance_without_doc(value) and not _has_comment_doc(o):
                # an instance of a documented class: its __doc__ is the class's, not its own
                cls = type(value)
                where = classes.get(cls, f"{cls.__module__}.{cls.__qualname__}")
                lines += [f".. py:data:: {o.name}", "", f"   An instance of :class:`{where}`.", ""]
                continue
            lines += [f".. {_DIRECTIVE[o.kind]}:: {o.name}"]
            if o.kind == "class":
                lines += ["   :members:", "   :show-inheritance:"]
                if issubclass(getattr(importlib.import_module(o.module), o.name), enum.Enum):
                    lines += ["   :undoc-members:"]  # the members of an enum are its vocabulary
            lines += [""]
        (folder / f"{mod_name}.rst").write_text("\n".join(lines), encoding="utf-8")
    index = [
        "API reference",
        "=============",
        "",
        f"Every public object of flatctl ({len(objects)} in the ``__all__`` of {len(pages)} public modules), "
        "generated from its docstring. Each is documented once, on the page of the module that defines it; "
        "the packages (``flatctl.controllers``, ``flatctl.vehicle``, ...) re-export most of them, and that is "
        "where a user imports them from.",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ]
    index += [f"   {m}" for m in pages]
    (folder / "index.rst").write_text("\n".join(index) + "\n", encoding="utf-8")
    return [o.target for o in objects]
