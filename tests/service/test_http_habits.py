"""The HTTP habits of issue 19 over real HTTP handling: security headers, HEAD, conditional
GET, paging links and bounds, CORS by configuration, the OpenAPI's bearer scheme and its
422 problem documents, the base IRI a server names itself by."""

from __future__ import annotations

from fastapi.testclient import TestClient

from service.app import create_app
from service.cli import served_base_iri
from service.paging import MAX_OFFSET
from tests.service.test_objects import buck_record, create

SECURITY = {
    "x-content-type-options": "nosniff",
    "content-security-policy": "frame-ancestors 'none'",
    "referrer-policy": "no-referrer",
}


def _secure(response) -> bool:  # type: ignore[no-untyped-def]
    return all(response.headers.get(name) == value for name, value in SECURITY.items())


def test_every_response_carries_the_security_headers(client: TestClient) -> None:
    assert _secure(client.get("/health"))
    missing = client.get("/objects/no-such-object")
    assert missing.status_code == 404 and _secure(missing)  # problems too
    assert _secure(client.get("/openapi.json"))
    assert _secure(client.post("/objects", json={}))  # 401/422 alike


def test_head_mirrors_get_without_a_body(client: TestClient, auth) -> None:  # type: ignore[no-untyped-def]
    created = create(client, auth, buck_record())
    for path in ("/health", "/objects", f"/objects/{created['id']}", "/openapi.json"):
        got, head = client.get(path), client.head(path)
        assert head.status_code == got.status_code, path
        assert head.content == b"", path
        assert head.headers["content-type"] == got.headers["content-type"], path
        assert head.headers.get("etag") == got.headers.get("etag"), path
    assert client.head("/objects/no-such-object").status_code == 404


def test_if_none_match_gives_304_for_the_current_etag_only(client: TestClient, auth) -> None:  # type: ignore[no-untyped-def]
    created = create(client, auth, buck_record())
    path = f"/objects/{created['id']}"
    etag = client.get(path).headers["etag"]
    same = client.get(path, headers={"If-None-Match": etag})
    assert same.status_code == 304 and same.content == b"" and same.headers["etag"] == etag
    assert _secure(same)
    # a list, and weak comparison: W/"1" and "1" match
    strong = etag.removeprefix("W/")
    assert client.get(path, headers={"If-None-Match": f'"x", {strong}'}).status_code == 304
    assert client.get(path, headers={"If-None-Match": '"stale"'}).status_code == 200
    assert client.head(path, headers={"If-None-Match": "*"}).status_code == 304
    # a change moves the ETag on: the old one no longer matches
    changed = client.patch(
        path, headers={**auth("curator"), "If-Match": etag}, json={"title": "Renamed buck"}
    )
    assert changed.status_code == 200, changed.text
    assert client.get(path, headers={"If-None-Match": etag}).status_code == 200


def test_pages_link_to_their_neighbours_and_offsets_are_bounded(client: TestClient, auth) -> None:  # type: ignore[no-untyped-def]
    for n in range(3):
        create(client, auth, buck_record(f"ACC-PAGE-{n}"))
    first = client.get("/objects", params={"limit": 2})
    links = first.headers["link"]
    assert 'rel="next"' in links and 'rel="prev"' not in links and 'rel="first"' in links
    assert "offset=2" in links and "limit=2" in links
    last = client.get("/objects", params={"limit": 2, "offset": 2})
    assert 'rel="next"' not in last.headers["link"] and 'rel="prev"' in last.headers["link"]
    for path in ("/objects", "/scans", "/jobs", "/assignments"):
        assert "link" in client.get(path).headers, path
        for offset in (2**63, MAX_OFFSET + 1, -1):
            refused = client.get(path, params={"offset": offset})
            assert refused.status_code == 422, (path, offset)
            assert refused.headers["content-type"] == "application/problem+json"
        assert client.get(path, params={"limit": 0}).status_code == 422
        assert client.get(path, params={"offset": MAX_OFFSET}).status_code == 200


def test_cors_only_for_the_configured_origins(settings) -> None:  # type: ignore[no-untyped-def]
    preflight = {"Origin": "https://museum.example", "Access-Control-Request-Method": "GET"}
    with TestClient(create_app(settings, sweep_jobs=False)) as closed:
        answer = closed.options("/objects", headers=preflight)
        assert "access-control-allow-origin" not in answer.headers  # default: none
    opened = settings.model_copy(
        update={"cors_origins": "https://museum.example, https://b.example/"}
    )
    with TestClient(create_app(opened, sweep_jobs=False)) as open_client:
        answer = open_client.options("/objects", headers=preflight)
        assert answer.headers["access-control-allow-origin"] == "https://museum.example"
        got = open_client.get("/objects", headers={"Origin": "https://b.example"})
        assert got.headers["access-control-allow-origin"] == "https://b.example"
        assert "link" in got.headers["access-control-expose-headers"].lower()
        other = open_client.get("/objects", headers={"Origin": "https://elsewhere.example"})
        assert "access-control-allow-origin" not in other.headers


def test_openapi_offers_bearer_keys_and_describes_422_as_a_problem(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    assert schema["components"]["securitySchemes"]["apiKey"]["scheme"] == "bearer"
    assert {"apiKey": []} in schema["security"]
    validating = 0
    for path, operations in schema["paths"].items():
        for method, operation in operations.items():
            answer = operation["responses"].get("422")
            if answer is None:
                continue
            validating += 1
            assert list(answer["content"]) == ["application/problem+json"], (method, path)
    assert validating >= 21  # the operations that disagreed before
    assert "HTTPValidationError" not in schema["components"]["schemas"]


def test_the_base_iri_follows_host_and_port() -> None:
    assert served_base_iri("127.0.0.1", 8000) == "http://127.0.0.1:8000/"
    assert served_base_iri("0.0.0.0", 9100) == "http://127.0.0.1:9100/"
    assert served_base_iri("museum.example", 80) == "http://museum.example:80/"
    assert served_base_iri("::", 8000) == "http://[::1]:8000/"
