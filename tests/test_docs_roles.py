"""The docs build's griffe extension (docs/scripts/sphinx_roles.py) on a small package.

What the strict build relies on: a role naming nothing in the package is logged as a
warning (so CI fails on a stale reference), while roles to documented objects become
links, and roles to private helpers, undocumented fields and outside libraries become
plain code; ``#:`` comments become docstrings.
"""

from __future__ import annotations

import importlib.util
import logging
import textwrap
from pathlib import Path

import pytest

griffe = pytest.importorskip("griffe")

_SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "scripts" / "sphinx_roles.py"


def _extension():
    spec = importlib.util.spec_from_file_location("sphinx_roles", _SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.SphinxRoles()


def _load(tmp_path: Path, source: str, sub: str = ""):
    pkg = tmp_path / "demo"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent(source))
    (pkg / "sub.py").write_text(textwrap.dedent(sub))
    extensions = griffe.load_extensions(_extension())
    return griffe.load("demo", search_paths=[str(tmp_path)], extensions=extensions)


SOURCE = '''
    """Package: :func:`documented`, :func:`~demo.documented`, :func:`_helper`,
    :data:`UNDOCUMENTED`, :data:`COMMENTED`, :func:`numpy.sum`, :class:`ValueError`,
    :mod:`.sub`, :func:`.sub.g`."""

    #: A constant documented by a comment,
    #: on two lines.
    COMMENTED = 1

    UNDOCUMENTED = 2


    def documented():
        """A documented function."""


    def _helper():
        """A private helper."""
'''

SUB = '''
    """A submodule."""


    def g():
        """See :func:`~demo.documented`."""
'''


def test_roles_become_links_or_plain_code_and_comments_docstrings(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        pkg = _load(tmp_path, SOURCE, SUB)
    doc = pkg.docstring.value
    assert doc.count("[`documented`][demo.documented]") == 2  # relative and full
    assert "[`.sub`][demo.sub]" in doc  # the leading dot: relative to the package
    assert "[`.sub.g`][demo.sub.g]" in doc
    for plain in ("`_helper`", "`UNDOCUMENTED`", "`numpy.sum`", "`ValueError`"):
        assert plain in doc and f"[{plain}]" not in doc
    assert "[`COMMENTED`][demo.COMMENTED]" in doc
    assert pkg["COMMENTED"].docstring.value == "A constant documented by a comment,\non two lines."
    assert pkg["UNDOCUMENTED"].docstring is None
    assert pkg["sub.g"].docstring.value == "See [`documented`][demo.documented]."
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


@pytest.mark.parametrize(
    "role", [":func:`demo.missing`", ":func:`missing`", ":mod:`.nosuch`", ":meth:`Nothing.here`"]
)
def test_a_role_naming_nothing_is_a_warning(tmp_path, caplog, role):
    with caplog.at_level(logging.WARNING):
        pkg = _load(tmp_path, f'"""See {role}."""\n')
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and role in warnings[0] and "names nothing" in warnings[0]
    assert "][" not in pkg.docstring.value  # plain code, never a link to nothing
