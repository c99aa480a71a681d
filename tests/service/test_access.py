"""The whole role x endpoint matrix: 401 without a (valid) key, 403 with the wrong role."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.keys.models import Role
from service.keys.permissions import ROLE_PERMISSIONS, Permission

MISSING = "00000000-0000-0000-0000-000000000000"

# Every route of the API, classified by hand: a new route fails this test until it is listed.
PUBLIC_READS = {
    ("GET", "/health"),
    ("GET", "/metrics"),
    ("GET", "/scans"),
    ("GET", "/scans/{scan_id}"),
    ("GET", "/scans/{scan_id}/file"),
    ("GET", "/jobs"),
    ("GET", "/jobs/{job_id}"),
    ("GET", "/jobs/{job_id}/files/{name}"),
    ("GET", "/objects"),
    ("GET", "/objects/{object_id}"),
    ("GET", "/vocabulary"),
    ("GET", "/context.jsonld"),
    ("GET", "/sparql"),
    ("POST", "/sparql"),
    ("GET", "/assignments"),
    ("GET", "/scans/{scan_id}/analysis"),
    ("GET", "/scans/{scan_id}/views/best.png"),
    ("GET", "/scans/{scan_id}/saliency.png"),
    ("GET", "/scans/{scan_id}/thumbnail.png"),
    ("GET", "/scans/{scan_id}/web.glb"),
    ("GET", "/scans/{scan_id}/preview.png"),
    ("GET", "/scans/{scan_id}/saliency.ply"),
    ("GET", "/scans/{scan_id}/similar"),
    ("GET", "/searches/{search_id}"),
    ("GET", "/objects/{object_id}/suggestions"),
    ("GET", "/fabrication-jobs/{job_id}"),
}
PROTECTED: dict[tuple[str, str], Permission | tuple[Permission, ...]] = {
    ("POST", "/scans"): Permission.write_collection,
    ("DELETE", "/scans/{scan_id}"): Permission.write_collection,
    ("PATCH", "/scans/{scan_id}"): Permission.write_collection,
    ("PATCH", "/jobs/{job_id}/files/{name}"): Permission.write_collection,
    ("POST", "/jobs/{job_id}/cancel"): tuple(Permission),  # any key: its own jobs
    ("POST", "/scans/{scan_id}/ingest"): Permission.write_collection,
    ("POST", "/scans/{scan_id}/analyses"): Permission.analyse,
    ("POST", "/objects/{object_id}/suggestions"): Permission.analyse,
    ("POST", "/search"): Permission.analyse,
    ("POST", "/scans/{scan_id}/segmentations"): (Permission.analyse, Permission.fabricate),
    ("POST", "/scans/{scan_id}/enhancements"): (Permission.analyse, Permission.fabricate),
    ("POST", "/fabrication-jobs"): (Permission.fabricate, Permission.write_collection),
    (
        "POST",
        "/objects/{object_id}/suggestions/{assignment_id}/accept",
    ): Permission.write_collection,
    (
        "POST",
        "/objects/{object_id}/suggestions/{assignment_id}/reject",
    ): Permission.write_collection,
    ("POST", "/keys"): Permission.manage_keys,
    ("GET", "/keys"): Permission.manage_keys,
    ("DELETE", "/keys/{key_id}"): Permission.manage_keys,
    ("GET", "/keys/me"): tuple(Permission),  # any valid key, asking about itself
    ("GET", "/audit"): Permission.manage_keys,
    ("POST", "/objects"): Permission.write_collection,
    ("POST", "/objects/import"): Permission.write_collection,
    ("POST", "/assignments"): Permission.analyse,
    ("POST", "/assignments/{assignment_id}/accept"): Permission.write_collection,
    ("POST", "/assignments/{assignment_id}/reject"): Permission.write_collection,
    ("PUT", "/objects/{object_id}"): Permission.write_collection,
    ("PATCH", "/objects/{object_id}"): Permission.write_collection,
    ("DELETE", "/objects/{object_id}"): Permission.write_collection,
}
# Who may do what, written out rather than derived from ROLE_PERMISSIONS.
ALLOWED_ROLES = {
    Permission.write_collection: {"curator", "admin"},
    Permission.analyse: {"curator", "researcher", "admin"},
    Permission.fabricate: {"fabricator", "admin"},
    Permission.manage_keys: {"admin"},
}


def _routes() -> set[tuple[str, str]]:
    paths = create_app().openapi()["paths"]
    return {(method.upper(), path) for path, operations in paths.items() for method in operations}


def test_every_route_is_classified() -> None:
    assert _routes() == PUBLIC_READS | set(PROTECTED)


def test_role_table_matches_the_permissions_module() -> None:
    for permission, roles in ALLOWED_ROLES.items():
        assert {r.value for r in Role if permission in ROLE_PERMISSIONS[r]} == roles


def _call(client: TestClient, method: str, path: str, headers: dict[str, str]) -> int:
    url = path.replace("{scan_id}", MISSING).replace("{key_id}", MISSING)
    url = url.replace("{job_id}", MISSING).replace("{name}", "x")
    url = url.replace("{object_id}", MISSING).replace("{assignment_id}", MISSING)
    if (method, path) == ("POST", "/scans"):
        return client.post(url, headers=headers, files={"file": ("a.ply", b"ply\n")}).status_code
    if (method, path) == ("POST", "/keys"):
        return client.post(url, headers=headers, json={"role": "researcher"}).status_code
    return client.request(method, url, headers=headers).status_code


@pytest.mark.parametrize(("method", "path"), sorted(PROTECTED))
def test_protected_route_by_role(
    client: TestClient, auth: Callable[[str], dict[str, str]], method: str, path: str
) -> None:
    needed = PROTECTED[(method, path)]
    permissions = needed if isinstance(needed, tuple) else (needed,)
    allowed = set().union(*(ALLOWED_ROLES[p] for p in permissions))
    assert _call(client, method, path, {}) == 401
    assert _call(client, method, path, {"Authorization": "Bearer hk_nope_nope"}) == 401
    assert _call(client, method, path, {"Authorization": "Basic dXNlcjpwYXNz"}) == 401
    for role in Role:
        status = _call(client, method, path, auth(role.value))
        if role.value in allowed:
            assert status not in (401, 403), (role, status)
        else:
            assert status == 403, (role, status)


@pytest.mark.parametrize(("method", "path"), sorted(PUBLIC_READS))
def test_public_reads_need_no_key(client: TestClient, method: str, path: str) -> None:
    url = path.replace("{scan_id}", MISSING).replace("{job_id}", MISSING).replace("{name}", "x")
    url = url.replace("{object_id}", MISSING)
    if path == "/sparql":
        query = {"query": "ASK { ?s ?p ?o }"}
        response = (
            client.get(url, params=query) if method == "GET" else client.post(url, data=query)
        )
        assert response.status_code == 200
        return
    assert client.request(method, url).status_code in (200, 404)


def test_401_carries_a_bearer_challenge_and_a_problem(client: TestClient) -> None:
    response = client.delete(f"/scans/{MISSING}")
    assert response.status_code == 401
    assert response.headers["www-authenticate"].startswith("Bearer")
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json()["status"] == 401


def test_revoked_key_is_refused(client: TestClient, auth: Callable[[str], dict[str, str]]) -> None:
    created = client.post("/keys", headers=auth("admin"), json={"role": "curator", "name": "temp"})
    assert created.status_code == 201
    key = created.json()
    curator = {"Authorization": f"Bearer {key['secret']}"}
    assert client.delete(f"/scans/{MISSING}", headers=curator).status_code == 404
    assert client.delete(f"/keys/{key['id']}", headers=auth("admin")).status_code == 200
    assert client.delete(f"/scans/{MISSING}", headers=curator).status_code == 401


def test_keys_are_stored_hashed(
    client: TestClient, auth: Callable[[str], dict[str, str]], session_factory
) -> None:  # type: ignore[no-untyped-def]
    from sqlalchemy import select

    from service.keys.models import ApiKey

    secret = client.post("/keys", headers=auth("admin"), json={"role": "researcher"}).json()[
        "secret"
    ]
    with session_factory() as session:
        stored = session.scalars(select(ApiKey.secret_sha256)).all()
    assert secret not in stored and all(len(h) == 64 for h in stored)
    listed = client.get("/keys", headers=auth("admin")).json()
    assert all("secret" not in k for k in listed)
