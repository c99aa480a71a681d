"""The ontology package is data plus pure code: its Turtle ships with it, it imports no service."""

from __future__ import annotations

import ast
import sys
from importlib.resources import files
from pathlib import Path

import ontology

PACKAGE = Path(ontology.__file__).parent
ALLOWED_THIRD_PARTY = {"rdflib", "pydantic", "pyshacl"}
PACKAGE_DATA = {"vocabulary.ttl", "shapes.ttl", "crmdig_alignment.ttl"}


def imported_top_level_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_only_rdflib_pydantic_pyshacl_and_the_standard_library() -> None:
    for path in sorted(PACKAGE.glob("*.py")):
        outside = imported_top_level_modules(path) - {"ontology", "__future__"}
        third_party = {name for name in outside if name not in sys.stdlib_module_names}
        assert third_party <= ALLOWED_THIRD_PARTY, f"{path.name} imports {third_party}"


def test_turtle_files_are_package_resources() -> None:
    shipped = {p.name for p in files("ontology").iterdir() if p.name.endswith(".ttl")}
    assert shipped == PACKAGE_DATA
