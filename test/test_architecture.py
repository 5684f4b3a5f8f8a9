"""What the import contracts (pyproject.toml, run by ``lint-imports``) do not check: size and self-description."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "thermal_attitude"
MAX_LINES = 600
SUBPACKAGES = sorted(p.parent for p in PACKAGE.rglob("*/__init__.py"))


def test_no_module_is_over_600_lines():
    sizes = {str(p.relative_to(PACKAGE.parent)): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    assert {name: n for name, n in sizes.items() if n > MAX_LINES} == {}


@pytest.mark.parametrize("package", SUBPACKAGES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_each_package_says_what_it_owns_and_what_it_may_import(package):
    doc = ast.get_docstring(ast.parse((package / "__init__.py").read_text())) or ""
    assert "Owns:" in doc and "May import:" in doc, doc
