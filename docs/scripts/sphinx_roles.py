"""A griffe extension for the docs build: Sphinx roles become links, ``#:`` comments docstrings.

The constants and fields are documented Sphinx-style, by a ``#:`` comment on the lines
just above them, which griffe does not read: each such comment becomes the object's
docstring first, so the site renders it.

The docstrings use Sphinx-style roles (``:func:`vgt.plan```, ``:class:`~vgt.motion.Motion```,
relative names such as ``:meth:`PaperProblem.kkt_residual``` or ``:mod:`.lifted```). mkdocstrings
renders Markdown, so this rewrites each role, once the package is loaded, into a
cross-reference ``[`name`][full.path]`` when the name resolves to a public object of the
package that has a docstring, and into plain code ``` `name` ``` otherwise (a private
helper, an outside library, an undocumented field: the site renders none of them). A role
that names nothing, neither in the package nor in an outside library, is a stale reference:
it is logged as a warning, so the strict build fails. Referenced from ``mkdocs.yml``.
"""

from __future__ import annotations

import builtins
import importlib.util
import re
from typing import Any

import griffe

_logger = griffe.get_logger("sphinx_roles")

_ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj):`(~?)([\w.]+)`")


def _resolve(obj: griffe.Object, name: str, pkg: griffe.Module) -> tuple[bool, str | None]:
    """Whether ``name`` seen from ``obj`` names an object of the package, and its page path.

    The path is None for an object the site does not render: a private one, or one
    without any docstring. A leading dot makes the name relative to the enclosing
    modules only (``.riccati`` seen from a module of ``vgt.kernels`` is
    ``vgt.kernels.riccati``).
    """
    scopes = []
    scope: griffe.Object | None = obj
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    relative = name.startswith(".")
    for base in scopes if relative else ["", *scopes]:
        path = f"{base}{name}" if relative else f"{base}.{name}" if base else name
        try:
            target = pkg.modules_collection.get_member(path)
        except (KeyError, ValueError, AttributeError, griffe.AliasResolutionError):
            continue
        if any(part.startswith("_") for part in target.path.split(".")):
            return True, None
        return True, path if target.has_docstrings else None
    return False, None


def _outside(name: str) -> bool:
    """Whether ``name`` is a builtin or belongs to an installed module other than ``vgt``."""
    root = name.split(".", 1)[0]
    if not root or root == "vgt":
        return False
    return hasattr(builtins, root) or importlib.util.find_spec(root) is not None


def _doc_comments(obj: griffe.Object, seen: set[str]) -> None:
    """Give every attribute under ``obj`` without a docstring its ``#:`` comment, if any."""
    if obj.path in seen:
        return
    seen.add(obj.path)
    # (an attribute of a type stub only, such as an alias, has no source lines of its own)
    collected = obj.filepath in obj.lines_collection  # type: ignore[operator]
    if obj.is_attribute and obj.docstring is None and obj.lineno is not None and collected:
        lines = obj.lines_collection[obj.filepath]  # type: ignore[index]
        first = obj.lineno - 1  # index of the line above the attribute
        while first > 0 and lines[first - 1].strip().startswith("#:"):
            first -= 1
        comment = [line.strip()[2:].strip() for line in lines[first : obj.lineno - 1]]
        if comment:
            obj.docstring = griffe.Docstring(
                "\n".join(comment), lineno=first + 1, endlineno=obj.lineno - 1, parent=obj
            )
    for member in obj.members.values():
        if isinstance(member, griffe.Object):  # not an alias
            _doc_comments(member, seen)


class SphinxRoles(griffe.Extension):
    """Read ``#:`` comments, then rewrite Sphinx roles, in every docstring of the package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk every object of ``pkg`` once it is loaded."""
        _doc_comments(pkg, set())
        self._walk(pkg, pkg, set())

    def _walk(self, obj: griffe.Object, pkg: griffe.Module, seen: set[str]) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(lambda m: self._link(obj, pkg, m), obj.docstring.value)
        for member in obj.members.values():
            if isinstance(member, griffe.Object):  # not an alias
                self._walk(member, pkg, seen)

    @staticmethod
    def _link(obj: griffe.Object, pkg: griffe.Module, m: re.Match[str]) -> str:
        short, name = m.group(1), m.group(2)
        shown = name.rsplit(".", 1)[-1] if short else name
        found, path = _resolve(obj, name, pkg)
        if not found and not _outside(name):
            line = obj.docstring.lineno if obj.docstring is not None else obj.lineno
            where = f"{obj.relative_filepath}:{line}"
            _logger.warning(f"{where}: {m.group(0)} names nothing ({obj.path})")
        return f"[`{shown}`][{path}]" if path else f"`{shown}`"
