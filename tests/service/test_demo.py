"""``heritage demo``: the catalogue as data, and loading it into a real running service."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from demo import DemoItem, demo_catalogue
from ontology.records import ObjectRecord, earliest_day, latest_day
from ontology.vocabulary import concept
from service.cli import main
from synthetic import PATTERN_MOTIFS, PATTERNS, generate_moulding
from tests.support.serve import Serve, free_port, wait_for

CATALOGUE = demo_catalogue()
BY_ACCESSION = {item.accession: item for item in CATALOGUE}
LIMIT = 8


def _record(item: DemoItem) -> ObjectRecord:
    made_from = "source-id" if item.made_from else None
    return ObjectRecord.model_validate(
        item.object_record(scan_id="scan-id", made_from_id=made_from)
    )


# --- the catalogue ----------------------------------------------------------------------------


def test_catalogue_is_deterministic_and_about_sixty_objects() -> None:
    assert 55 <= len(CATALOGUE) <= 65
    assert demo_catalogue() == CATALOGUE
    assert len(BY_ACCESSION) == len(CATALOGUE)
    assert len({item.spec.seed for item in CATALOGUE}) == len(CATALOGUE)  # distinct bytes
    assert all(item.accession.startswith("JACK-") for item in CATALOGUE)


def test_catalogue_covers_every_pattern_kind_and_variation() -> None:
    assert {item.spec.pattern for item in CATALOGUE} == set(PATTERNS)
    kinds = Counter(item.kind for item in CATALOGUE)
    assert {"moulding", "mould", "buck", "running-mould"} <= set(kinds)
    assert all(item.spec.kind == item.kind for item in CATALOGUE)
    specs = [item.spec for item in CATALOGUE]
    periods = {s.period_mm for s in specs}
    assert min(periods) >= 25 and max(periods) <= 90 and len(periods) >= 5
    assert any(s.repeats % 1 for s in specs)  # fractional repeats
    assert any(s.phase for s in specs) and len({s.scale for s in specs}) >= 3
    assert all(20_000 <= s.target_vertices <= 60_000 for s in specs)
    assert any(s.noise_mm for s in specs) and any(s.holes for s in specs)
    assert any(s.ragged_ends for s in specs) and any(s.random_pose for s in specs)
    assert any(s.colour for s in specs)
    painted = [s for s in specs if s.paint_layers]
    assert painted and all(s.kind == "moulding" and 1 <= s.paint_layers <= 3 for s in painted)


def test_about_two_thirds_are_labelled() -> None:
    labelled = [item for item in CATALOGUE if item.labelled]
    assert 0.55 <= len(labelled) / len(CATALOGUE) <= 0.75
    for item in CATALOGUE:
        record = _record(item)
        if item.labelled:
            assert record.style == "regency"
            assert record.patterns == [item.spec.pattern]
            assert record.motifs == sorted(PATTERN_MOTIFS[item.spec.pattern])
        else:
            assert (record.patterns, record.motifs, record.style) == ([], [], None)
        assert record.kind and record.title and record.materials and record.storage_location
        assert record.accession_id == item.accession
        assert record.maker is not None and record.maker.name == "George Jackson and Sons"
    # labelled and unlabelled records among the mouldings, the moulds and the bucks alike
    for kind in ("moulding", "mould", "buck"):
        assert {item.labelled for item in CATALOGUE if item.kind == kind} == {True, False}


def test_dates_lie_in_the_regency_workshop_years() -> None:
    for item in CATALOGUE:
        date = _record(item).production_date
        assert date is not None and date.begin and date.end
        assert 1780 <= earliest_day(date.begin).year <= latest_day(date.end).year <= 1840


def test_every_slug_is_in_the_vocabulary() -> None:
    schemes = {
        "techniques": "techniques",
        "materials": "materials",
        "patterns": "patterns",
        "motifs": "motifs",
    }
    for item in CATALOGUE:
        record = _record(item)
        assert concept(record.kind, "object-types"), record.kind
        for attribute, scheme in schemes.items():
            for slug in getattr(record, attribute):
                assert concept(slug, scheme), (item.accession, attribute, slug)
        if record.style:
            assert concept(record.style, "styles")
        if record.cross_section:
            assert concept(record.cross_section, "cross-sections")
        for identifier in record.identifiers:
            assert concept(identifier.type, "identifier-types")


def test_chains_point_back_at_earlier_items_of_the_right_kind() -> None:
    position = {item.accession: i for i, item in enumerate(CATALOGUE)}
    source_kind = {"mould": "buck", "moulding": "mould"}
    chained = [item for item in CATALOGUE if item.made_from]
    assert chained
    for item in chained:
        assert item.made_from is not None
        source = BY_ACCESSION[item.made_from]
        assert position[source.accession] < position[item.accession]
        assert source_kind[item.kind] == source.kind
        assert source.spec.pattern == item.spec.pattern
        assert (source.spec.period_mm, source.spec.scale) == (item.spec.period_mm, item.spec.scale)
    for item in CATALOGUE:
        record = _record(item)
        if item.kind == "buck":
            assert record.techniques == ["carving"]
            assert set(record.materials) <= {"hardwood", "softwood"}
        if item.made_from and item.kind == "moulding":
            assert record.techniques == ["casting"]
            assert set(record.materials) <= {"plaster", "composition-plaster"}
        if "running" in record.techniques:
            assert item.spec.pattern == "plain" and item.made_from is None
    assert any("running" in _record(item).techniques for item in CATALOGUE)
    # the first LIMIT items hold a whole chain with two casts
    first = CATALOGUE[:LIMIT]
    assert [item.kind for item in first[:4]] == ["buck", "mould", "moulding", "moulding"]


def test_records_agree_with_the_generated_truth() -> None:
    """What a labelled record says is what the mesh was generated with."""
    sample = (
        CATALOGUE[:LIMIT]
        + [item for item in CATALOGUE if item.kind == "running-mould" or item.spec.holes][:4]
    )
    for item in sample:
        truth = generate_moulding(item.spec).truth
        assert (truth["kind"], truth["pattern"]) == (item.kind, item.spec.pattern)
        record = _record(item)
        if item.labelled:
            assert record.motifs == sorted(truth["motifs"])
            assert record.cross_section == truth["cross_section"], item.accession
            assert record.style == truth["style"]


# --- the accession filter ---------------------------------------------------------------------


def test_objects_filter_by_accession(client: TestClient, auth: Callable[[str], dict]) -> None:  # type: ignore[type-arg]
    for accession in ("JACK-9001", "JACK-9002"):
        record = {"kind": "buck", "title": "A buck", "identifiers": [{"value": accession}]}
        assert client.post("/objects", headers=auth("curator"), json=record).status_code == 201
    page = client.get("/objects", params={"accession": "JACK-9002"}).json()
    assert page["total"] == 1
    assert page["items"][0]["record"]["identifiers"][0]["value"] == "JACK-9002"
    assert client.get("/objects", params={"accession": "JACK-9"}).json()["total"] == 0
    assert client.get("/objects").json()["total"] == 2


# --- loading into a running service -----------------------------------------------------------


@pytest.fixture(scope="module")
def serve(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Serve]:
    tmp = tmp_path_factory.mktemp("demo")
    # with its worker, which ingests; no analysis after each ingest: the embedded worker
    # serves every queue in turn, so analyses made ingests of the demo wait past the test's
    # deadline on a loaded machine (the queues apart are issue 20's)
    running = Serve(tmp / "data", tmp / "serve.log", HERITAGE_ANALYSIS_ON_INGEST="false")
    try:
        yield running
    finally:
        running.stop()


def _secret(serve: Serve, role: str) -> str:
    return serve.key(role)["Authorization"].removeprefix("Bearer ")


def _demo(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["demo", "--no-progress", *args])
    out, err = capsys.readouterr()
    return code, out, err


def _total(serve: Serve, path: str, **params: str) -> int:
    response = httpx.get(f"{serve.url}{path}", params={"limit": 1, **params}, timeout=10)
    return int(response.json()["total"])


def _object(serve: Serve, accession: str) -> dict[str, Any]:
    page = httpx.get(f"{serve.url}/objects", params={"accession": accession}, timeout=10).json()
    assert page["total"] == 1, accession
    return dict(page["items"][0])


def test_demo_loads_once_and_then_adds_nothing(
    serve: Serve, capsys: pytest.CaptureFixture[str]
) -> None:
    key = _secret(serve, "curator")
    code, out, err = _demo(capsys, "--url", serve.url, "--key", key, "--limit", str(LIMIT))
    assert code == 0, err
    assert f"objects: {LIMIT} created, 0 already present" in out
    assert f"scans: {LIMIT} uploaded, 0 already present" in out
    assert _total(serve, "/objects") == LIMIT
    assert _total(serve, "/scans") == LIMIT

    ids = {}
    for item in CATALOGUE[:LIMIT]:
        obj = _object(serve, item.accession)
        ids[item.accession] = obj["id"]
        record = obj["record"]
        assert record["kind"] == item.kind and record["title"] == item.record["title"]
        assert record.get("made_from") == (ids[item.made_from] if item.made_from else None)
        assert bool(record.get("patterns")) == item.labelled
        assert record.get("style") == ("regency" if item.labelled else None)
        assert len(record["scans"]) == 1
        scan_id = record["scans"][0]["scan"]
        scan = httpx.get(f"{serve.url}/scans/{scan_id}", timeout=10).json()
        assert scan["filename"] == item.filename and scan["declared_units"] == "mm"
    assert {item.labelled for item in CATALOGUE[:LIMIT]} == {True, False}
    # the worker takes the generated meshes like any upload
    wait_for(
        lambda: _total(serve, "/scans", status="ready") == LIMIT, timeout=60, what="ingest of all"
    )

    # again: every accession is found, nothing is generated or added
    code, out, err = _demo(capsys, "--url", serve.url, "--key", key, "--limit", str(LIMIT))
    assert code == 0, err
    assert f"objects: 0 created, {LIMIT} already present" in out
    assert f"scans: 0 uploaded, {LIMIT} already present" in out
    assert _total(serve, "/objects") == LIMIT
    assert _total(serve, "/scans") == LIMIT


def test_demo_explains_a_bad_key_and_an_absent_service(
    serve: Serve, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("HERITAGE_API_KEY", raising=False)
    code, _, err = _demo(capsys, "--url", serve.url)
    assert code == 2 and "heritage keys create --role curator" in err and "--key" in err

    # one past what is loaded, so there is something to write
    past = ["--url", serve.url, "--limit", str(LIMIT + 1)]
    objects_before = _total(serve, "/objects")
    code, _, err = _demo(capsys, *past, "--key", "hk_not_a_key")
    assert code == 1
    assert "401" in err and "refused the API key" in err and "curator" in err

    monkeypatch.setenv("HERITAGE_API_KEY", _secret(serve, "researcher"))
    code, _, err = _demo(capsys, *past)
    assert code == 1
    assert "403" in err and "researcher" in err and "--role curator" in err
    assert _total(serve, "/objects") == objects_before

    code, _, err = _demo(capsys, "--url", f"http://127.0.0.1:{free_port()}", "--key", "k")
    assert code == 1 and "not reachable" in err and "heritage serve" in err
