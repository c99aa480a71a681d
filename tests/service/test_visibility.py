"""Who sees what through the REST API: every list, count, record, file and job shows each
viewer only what their level allows (service.access), on both stacks."""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any

import pytest
import trimesh
from fastapi.testclient import TestClient

from tests.service.test_objects import buck_record
from tests.support.meshes import box_mesh

Auth = Callable[[str], dict[str, str]]
VIEWERS = ("anonymous", "researcher", "fabricator", "curator", "admin")
#: the settings of the matrix's columns, and the viewers each must be shown to
SETTINGS: dict[str, dict[str, Any]] = {
    "public": {},
    "restricted": {"visibility": "restricted"},
    "private": {"visibility": "private"},
    "embargoed": {"visibility": "restricted", "embargo_until": "2999-01-01"},
    "past-embargo": {"visibility": "private", "embargo_until": "2001-01-01"},
}
SEEN_BY = {
    "public": set(VIEWERS),
    "restricted": {"researcher", "fabricator", "curator", "admin"},
    "private": {"curator", "admin"},
    "embargoed": {"researcher", "fabricator", "curator", "admin"},
    "past-embargo": set(VIEWERS),
}


def headers(auth: Auth, viewer: str) -> dict[str, str]:
    return {} if viewer == "anonymous" else auth(viewer)


def ply_bytes(size: float) -> bytes:
    vertices, faces = box_mesh(1, (size, size, size))
    data: bytes = trimesh.Trimesh(vertices, faces).export(file_type="ply")
    return data


def upload(client: TestClient, auth: Auth, size: float, **fields: str) -> dict[str, Any]:
    response = client.post(
        "/scans",
        headers=auth("curator"),
        data=fields,
        files={"file": (f"box-{size}.ply", io.BytesIO(ply_bytes(size)), "model/ply")},
    )
    assert response.status_code == 201, response.text
    return response.json()  # type: ignore[no-any-return]


@pytest.fixture
def objects(client: TestClient, auth: Auth) -> dict[str, dict[str, Any]]:
    made = {}
    for n, (name, setting) in enumerate(SETTINGS.items()):
        record = buck_record(f"VIS-{n}") | {"title": f"Buck {name}"} | setting
        response = client.post("/objects", headers=auth("curator"), json=record)
        assert response.status_code == 201, response.text
        made[name] = response.json()
    return made


def test_objects_lists_counts_and_records_follow_the_matrix(
    client: TestClient, auth: Auth, objects: dict[str, dict[str, Any]]
) -> None:
    for viewer in VIEWERS:
        key = headers(auth, viewer)
        listed = client.get("/objects", headers=key).json()
        seen = {o["record"]["title"].removeprefix("Buck ") for o in listed["items"]}
        expected = {name for name, viewers in SEEN_BY.items() if viewer in viewers}
        assert seen == expected, viewer
        assert listed["total"] == len(expected), viewer  # no count gives the others away
        for name, obj in objects.items():
            status = client.get(f"/objects/{obj['id']}", headers=key).status_code
            turtle = client.get(
                f"/objects/{obj['id']}", headers=key | {"Accept": "text/turtle"}
            ).status_code
            want = 200 if viewer in SEEN_BY[name] else 404  # not 403: nothing is revealed
            assert (status, turtle) == (want, want), (viewer, name)


def test_a_bad_visibility_or_embargo_is_a_clear_422(client: TestClient, auth: Auth) -> None:
    for bad in (
        {"visibility": "secret"},
        {"visibility": "public", "embargo_until": "2999-01-01"},
        {"embargo_until": "next year"},
        {"field_visibility": {"title": "private"}},  # the title always shows
        {"field_visibility": {"storage_location": "public"}},
        {"rights": {"licence": "https://example.org/my-licence"}},
    ):
        response = client.post("/objects", headers=auth("curator"), json=buck_record("BAD-1") | bad)
        assert response.status_code == 422, (bad, response.text)
        assert response.headers["content-type"] == "application/problem+json"
    assert client.get("/objects", headers=auth("curator")).json()["total"] == 0  # nothing kept


def test_an_embargo_alone_means_private_until_then(client: TestClient, auth: Auth) -> None:
    record = buck_record("EMB-1") | {"embargo_until": "2999-06-30"}
    created = client.post("/objects", headers=auth("curator"), json=record).json()
    assert created["record"]["visibility"] == "private"
    assert client.get(f"/objects/{created['id']}", headers=auth("researcher")).status_code == 404


def test_withheld_fields_are_left_out_below_their_level(client: TestClient, auth: Auth) -> None:
    record = buck_record("FLD-1") | {
        "storage_location": "Strong room 2, shelf 9",
        "field_visibility": {"storage_location": "private", "maker": "restricted"},
    }
    obj = client.post("/objects", headers=auth("curator"), json=record).json()
    shown = {
        viewer: client.get(f"/objects/{obj['id']}", headers=headers(auth, viewer)).json()["record"]
        for viewer in ("anonymous", "researcher", "curator")
    }
    assert "storage_location" not in shown["anonymous"] and "maker" not in shown["anonymous"]
    assert not shown["anonymous"].get("field_visibility")  # nor which fields are withheld
    assert "storage_location" not in shown["researcher"] and "maker" in shown["researcher"]
    assert shown["curator"]["storage_location"] == "Strong room 2, shelf 9"
    assert shown["curator"]["field_visibility"] == record["field_visibility"]
    public_graph = client.get(f"/objects/{obj['id']}", headers={"Accept": "text/turtle"}).text
    assert "Strong room" not in public_graph and "George Jackson" not in public_graph
    curators_graph = client.get(
        f"/objects/{obj['id']}", headers=auth("curator") | {"Accept": "text/turtle"}
    ).text
    assert "Strong room" in curators_graph
    # the list shows the same withheld record as the object's own page
    (listed,) = client.get("/objects").json()["items"]
    assert {k: v for k, v in listed["record"].items() if v is not None} == shown["anonymous"]


def test_scans_inherit_from_their_objects_unless_set(client: TestClient, auth: Auth) -> None:
    inherits = upload(client, auth, 10.0)
    own_public = upload(client, auth, 11.0, visibility="public")
    own_private = upload(client, auth, 12.0, visibility="private")
    loose = upload(client, auth, 13.0)
    record = buck_record("SCN-1") | {
        "visibility": "restricted",
        "scans": [{"scan": s["id"]} for s in (inherits, own_public, own_private)],
    }
    obj = client.post("/objects", headers=auth("curator"), json=record)
    assert obj.status_code == 201, obj.text
    levels = {
        s["id"]: client.get(f"/scans/{s['id']}", headers=auth("curator")).json()["access"]["level"]
        for s in (inherits, own_public, own_private, loose)
    }
    assert levels == {
        inherits["id"]: "restricted",
        own_public["id"]: "public",
        own_private["id"]: "private",
        loose["id"]: "public",
    }
    seen_by = {
        "anonymous": {own_public["id"], loose["id"]},
        "researcher": {inherits["id"], own_public["id"], loose["id"]},
        "curator": {inherits["id"], own_public["id"], own_private["id"], loose["id"]},
    }
    for viewer, expected in seen_by.items():
        key = headers(auth, viewer)
        page = client.get("/scans", headers=key).json()
        assert {s["id"] for s in page["items"]} == expected and page["total"] == len(expected)
        for scan in (inherits, own_public, own_private, loose):
            want = 200 if scan["id"] in expected else 404
            assert client.get(f"/scans/{scan['id']}/file", headers=key).status_code == want
            # the scan's ingest job (the service's own work) follows the scan
            jobs = client.get("/jobs", params={"scan_id": scan["id"]}, headers=key).json()
            assert (jobs["total"] > 0) == (scan["id"] in expected), (viewer, scan["id"])
    # the public view of the restricted object's scans is the public one only
    public_record = client.get("/objects").json()["items"]
    assert public_record == []  # the object itself is restricted
    researcher_record = client.get(f"/objects/{obj.json()['id']}", headers=auth("researcher"))
    linked = {s["scan"] for s in researcher_record.json()["record"]["scans"]}
    assert linked == {inherits["id"], own_public["id"]}  # not the private one


def test_changing_an_object_or_a_scan_moves_what_inherits(client: TestClient, auth: Auth) -> None:
    scan = upload(client, auth, 14.0)
    record = buck_record("CHG-1") | {"scans": [{"scan": scan["id"]}]}
    obj = client.post("/objects", headers=auth("curator"), json=record).json()
    assert client.get(f"/scans/{scan['id']}").status_code == 200
    patched = client.patch(
        f"/objects/{obj['id']}", headers=auth("curator"), json={"visibility": "private"}
    )
    assert patched.status_code == 200, patched.text
    assert client.get(f"/scans/{scan['id']}").status_code == 404
    assert client.get("/jobs", params={"scan_id": scan["id"]}).json()["total"] == 0
    # the scan's own setting wins over its object's
    opened = client.patch(
        f"/scans/{scan['id']}", headers=auth("curator"), json={"visibility": "public"}
    )
    assert opened.status_code == 200, opened.text
    assert client.get(f"/scans/{scan['id']}").json()["access"]["level"] == "public"
    assert client.get("/jobs", params={"scan_id": scan["id"]}).json()["total"] > 0
    # back to inheriting; then the object is deleted and nothing restricts the scan
    client.patch(f"/scans/{scan['id']}", headers=auth("curator"), json={"visibility": "inherit"})
    assert client.get(f"/scans/{scan['id']}").status_code == 404
    assert client.delete(f"/objects/{obj['id']}", headers=auth("curator")).status_code == 204
    assert client.get(f"/scans/{scan['id']}").status_code == 200


def test_upload_fields_are_checked_and_unknown_ones_refused(client: TestClient, auth: Auth) -> None:
    for fields in (
        {"visibility": "secret"},
        {"visibility": "public", "embargo_until": "2999-01-01"},
        {"embargo_until": "soon", "visibility": "private"},
        {"licence": "https://example.org/free"},
        {"rights_holder": "A museum"},  # without a licence
        {"restricted": "true"},  # a misspelt field is refused, not ignored
    ):
        response = client.post(
            "/scans",
            headers=auth("curator"),
            data=fields,
            files={"file": ("box.ply", io.BytesIO(ply_bytes(9.0)), "model/ply")},
        )
        assert response.status_code == 422, (fields, response.text)
    assert client.get("/scans", headers=auth("curator")).json()["total"] == 0


def test_a_public_record_does_not_name_what_it_was_made_from_when_that_is_hidden(
    client: TestClient, auth: Auth
) -> None:
    from tests.service.test_objects import mould_record

    buck = client.post(
        "/objects", headers=auth("curator"), json=buck_record("MF-1") | {"visibility": "private"}
    ).json()
    mould = client.post("/objects", headers=auth("curator"), json=mould_record(buck["id"], "MF-2"))
    assert mould.status_code == 201, mould.text
    mould_id = mould.json()["id"]
    anonymous = client.get(f"/objects/{mould_id}").json()
    assert "made_from" not in anonymous["record"] and "made_from" not in anonymous["links"]
    turtle = client.get(f"/objects/{mould_id}", headers={"Accept": "text/turtle"}).text
    assert buck["id"] not in turtle
    query = f"ASK {{ ?production ?p <{buck['iri']}> }}"
    asked = {
        viewer: client.post(
            "/sparql",
            data={"query": query},
            headers=headers(auth, viewer) | {"Accept": "application/sparql-results+json"},
        ).json()["boolean"]
        for viewer in ("anonymous", "researcher", "curator")
    }
    assert asked == {"anonymous": False, "researcher": False, "curator": True}
    assert (
        client.get(f"/objects/{mould_id}", headers=auth("curator")).json()["record"]["made_from"]
        == buck["id"]
    )
