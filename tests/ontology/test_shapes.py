"""Every targeted SHACL shape has fixtures that conform and fixtures it rejects, as documented."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rdflib import Graph, URIRef

from ontology.namespaces import HER, SH
from ontology.validation import load_shapes, validate

FIXTURES = Path(__file__).parent / "shape_fixtures"
EXPECT = re.compile(r"^# expect: (\S+) \| (.+)$", re.MULTILINE)
TARGETS = (SH.targetClass, SH.targetNode, SH.targetSubjectsOf, SH.targetObjectsOf, SH.target)


def targeted_shape_names() -> set[str]:
    shapes = load_shapes()
    named = {
        subject
        for target in TARGETS
        for subject in shapes.subjects(target, None)
        if isinstance(subject, URIRef)
    }
    return {str(shape).removeprefix(str(HER)) for shape in named}


def fixture_files(prefix: str) -> list[Path]:
    return sorted(FIXTURES.glob(f"*/{prefix}*.ttl"))


def fixture_id(path: Path) -> str:
    return f"{path.parent.name}/{path.stem}"


def test_every_targeted_shape_has_both_kinds_of_fixture() -> None:
    for name in sorted(targeted_shape_names()):
        assert list((FIXTURES / name).glob("conforming*.ttl")), f"{name}: no conforming fixture"
        assert list((FIXTURES / name).glob("violating*.ttl")), f"{name}: no violating fixture"


def test_every_fixture_directory_names_a_shape() -> None:
    directories = {path.name for path in FIXTURES.iterdir() if path.is_dir()}
    assert directories == targeted_shape_names()


@pytest.mark.parametrize("path", fixture_files("conforming"), ids=fixture_id)
def test_conforming_fixture_validates(path: Path) -> None:
    report = validate(Graph().parse(path, format="turtle"))
    assert report.conforms, report.text
    assert report.results == []


@pytest.mark.parametrize("path", fixture_files("violating"), ids=fixture_id)
def test_violating_fixture_is_reported_by_its_shape(path: Path) -> None:
    expectations = EXPECT.findall(path.read_text(encoding="utf-8"))
    assert expectations, f"{path.name} declares no '# expect: <path> | <message>' line"
    report = validate(Graph().parse(path, format="turtle"))
    assert not report.conforms
    shape = str(HER[path.parent.name])
    own = [r for r in report.results if r["source_shape"] == shape]
    for expected_path, expected_text in expectations:
        wanted_path = None if expected_path == "-" else expected_path
        assert any(r["path"] == wanted_path and expected_text in str(r["message"]) for r in own), (
            f"{path.name}: no {wanted_path} result containing {expected_text!r}\n{report.text}"
        )
