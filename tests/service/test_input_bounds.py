"""Bounded input: JSON bodies, record texts and lists, file names and units. Each refusal is
a clear 4xx problem and leaves nothing behind."""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from ontology.records import MAX_IDENTIFIER, MAX_LIST, MAX_LONG_TEXT, MAX_TEXT
from tests.service.test_bad_input import assert_problem
from tests.service.test_objects import buck_record
from tests.service.test_visibility import ply_bytes

Auth = Callable[[str], dict[str, str]]


def _objects(client: TestClient, auth: Auth) -> int:
    return int(client.get("/objects", headers=auth("curator")).json()["total"])


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"title": "x" * (MAX_TEXT + 1)}, "at most 500 characters"),
        ({"description": "y" * (MAX_LONG_TEXT + 1)}, "at most 20000 characters"),
        ({"identifiers": [{"value": "z" * (MAX_IDENTIFIER + 1)}]}, "at most 200 characters"),
        ({"materials": [f"m{i}" for i in range(MAX_LIST + 1)]}, "at most 50 items"),
        ({"installation_locations": [f"No. {i}" for i in range(MAX_LIST + 1)]}, "at most 50"),
        ({"title": "Buck \u202eregdab"}, "U+202E"),  # a right-to-left override
        ({"maker": {"name": "Jack\u2066son"}}, "U+2066"),
        ({"storage_location": "Store\x07B"}, "U+0007"),
        ({"title": "two\nlines"}, "U+000A"),  # a title is one line; a description may not be
    ],
)
def test_record_texts_and_lists_have_maxima(
    client: TestClient, auth: Auth, change: dict[str, Any], words: str
) -> None:
    response = client.post("/objects", headers=auth("curator"), json=buck_record() | change)
    assert_problem(response, 422, words)
    assert _objects(client, auth) == 0
    # at the maximum it is taken
    fine = client.post(
        "/objects",
        headers=auth("curator"),
        json=buck_record() | {"description": "line one\nline two\t" + "w" * (MAX_LONG_TEXT - 20)},
    )
    assert fine.status_code == 201, fine.text


def _chunks(data: bytes) -> Iterator[bytes]:
    for start in range(0, len(data), 64 * 1024):
        yield data[start : start + 64 * 1024]


def test_a_json_body_past_the_limit_is_a_413_before_it_is_read(
    client: TestClient, auth: Auth
) -> None:
    huge = b'{"kind": "buck", "title": "t", "identifiers": [{"value": "a"}], "description": "'
    huge += b"d" * (2 * 1024**2) + b'"}'
    json_type = {"Content-Type": "application/json"}
    declared = client.post("/objects", headers=auth("curator") | json_type, content=huge)
    assert_problem(declared, 413, "at most 1,048,576 bytes")
    chunked = client.post("/objects", headers=auth("curator") | json_type, content=_chunks(huge))
    assert_problem(chunked, 413, "at most")
    merge = {"Content-Type": "application/merge-patch+json"}
    patched = client.patch("/objects/nope", headers=auth("curator") | merge, content=huge)
    assert_problem(patched, 413, "at most")
    assert _objects(client, auth) == 0


def test_a_file_name_that_reads_otherwise_is_refused(client: TestClient, auth: Auth) -> None:
    for name in ("scan\u202egnp.ply", "scan\u2067.ply", "scan\u200f.ply"):
        response = client.post(
            "/scans",
            headers=auth("curator"),
            files={"file": (name, io.BytesIO(ply_bytes(3.0)), "model/ply")},
        )
        assert_problem(response, 422, "bidirectional")
    assert client.get("/scans", headers=auth("curator")).json()["total"] == 0


def test_the_same_bytes_with_other_units_is_a_409_that_says_how(
    client: TestClient, auth: Auth
) -> None:
    def send(**fields: str) -> Any:
        return client.post(
            "/scans",
            headers=auth("curator"),
            data=fields,
            files={"file": ("box.ply", io.BytesIO(ply_bytes(5.0)), "model/ply")},
        )

    first = send(units="mm")
    assert first.status_code == 201, first.text
    scan_id = first.json()["id"]
    assert send(units="mm").status_code == 200  # the same again: the same scan
    assert send().status_code == 200  # no units said: nothing to disagree with
    refused = send(units="cm")
    assert_problem(refused, 409, f'PATCH /scans/{scan_id} {{"units": "cm"}}')
    assert refused.json()["declared_units"] == "mm"
    patched = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json={"units": "cm"})
    assert patched.status_code == 200, patched.text
    assert patched.json()["declared_units"] == "cm" and "ingest_job" in patched.json()["links"]
    bad = client.patch(f"/scans/{scan_id}", headers=auth("curator"), json={"units": "furlong"})
    assert_problem(bad, 422, "mm")
    assert client.get("/scans", headers=auth("curator")).json()["total"] == 1
