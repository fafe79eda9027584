"""A griffe extension for the docs build: Sphinx roles in docstrings become links.

The docstrings use Sphinx-style roles (``:func:`vgt.plan```, ``:class:`~vgt.motion.Motion```,
relative names such as ``:meth:`PaperProblem.kkt_residual```). mkdocstrings renders
Markdown, so this rewrites each role, once the package is loaded, into a
cross-reference ``[`name`][full.path]`` when the name resolves to a public object
of the package, and into plain code ``` `name` ``` otherwise (a private helper, an
outside library). Referenced from ``mkdocs.yml``.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:func|class|meth|data|attr|mod|exc|obj):`(~?)([\w.]+)`")


def _resolve(obj: griffe.Object, name: str, pkg: griffe.Module) -> str | None:
    """The full path of ``name`` seen from ``obj``, or None."""
    scopes = []
    scope: griffe.Object | None = obj
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    for base in ["", *scopes]:
        path = f"{base}.{name}" if base else name
        try:
            target = pkg.modules_collection.get_member(path)
        except (KeyError, ValueError, AttributeError, griffe.AliasResolutionError):
            continue
        if any(part.startswith("_") for part in target.path.split(".")):
            return None  # private: documented nowhere
        return path
    return None


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring of the loaded package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk every object of ``pkg`` once it is loaded."""
        self._walk(pkg, pkg, set())

    def _walk(self, obj: griffe.Object, pkg: griffe.Module, seen: set[str]) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(lambda m: self._link(obj, pkg, m), obj.docstring.value)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member, pkg, seen)

    @staticmethod
    def _link(obj: griffe.Object, pkg: griffe.Module, m: re.Match[str]) -> str:
        short, name = m.group(1), m.group(2)
        shown = name.rsplit(".", 1)[-1] if short else name
        path = _resolve(obj, name, pkg)
        return f"[`{shown}`][{path}]" if path else f"`{shown}`"
