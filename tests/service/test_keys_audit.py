"""Keys with a name, an expiry and their last use, a key's own view of itself, and the audit
log of every write (issue 19)."""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime, timedelta

from fastapi.testclient import TestClient
from sqlalchemy import update

from service.keys.models import ApiKey
from tests.service.test_objects import buck_record

Auth = Callable[[str], dict[str, str]]


def _issue(client: TestClient, auth: Auth, **body) -> dict:  # type: ignore[no-untyped-def,type-arg]
    created = client.post("/keys", headers=auth("admin"), json=body)
    assert created.status_code == 201, created.text
    return created.json()


def _bearer(key: dict) -> dict[str, str]:  # type: ignore[type-arg]
    return {"Authorization": f"Bearer {key['secret']}"}


def test_a_key_knows_its_name_expiry_and_last_use(client: TestClient, auth: Auth) -> None:
    soon = datetime.now(UTC) + timedelta(days=30)
    key = _issue(
        client, auth, role="researcher", name="Dr Smith's laptop", expires_at=soon.isoformat()
    )
    assert key["last_used_at"] is None and key["name"] == "Dr Smith's laptop"
    me = client.get("/keys/me", headers=_bearer(key))
    assert me.status_code == 200, me.text
    mine = me.json()
    assert mine["id"] == key["id"] and mine["role"] == "researcher" and "secret" not in mine
    assert abs(datetime.fromisoformat(mine["expires_at"]) - soon) < timedelta(milliseconds=1)
    used = datetime.fromisoformat(mine["last_used_at"])
    assert abs(used - datetime.now(UTC)) < timedelta(minutes=1)
    listed = {k["id"]: k for k in client.get("/keys", headers=auth("admin")).json()}
    assert listed[key["id"]]["last_used_at"] is not None
    assert client.get("/keys/me").status_code == 401  # no key, nothing to describe


def test_an_expired_key_is_refused_with_the_reason(
    client: TestClient, auth: Auth, session_factory
) -> None:  # type: ignore[no-untyped-def]
    key = _issue(
        client,
        auth,
        role="curator",
        expires_at=(datetime.now(UTC) + timedelta(hours=1)).isoformat(),
    )
    assert client.get("/keys/me", headers=_bearer(key)).status_code == 200
    with session_factory() as session:  # an hour passes
        past = datetime.now(UTC) - timedelta(seconds=1)
        session.execute(update(ApiKey).where(ApiKey.id == key["id"]).values(expires_at=past))
        session.commit()
    refused = client.get("/keys/me", headers=_bearer(key))
    assert refused.status_code == 401 and "expired" in refused.json()["detail"]
    assert client.post("/objects", headers=_bearer(key), json=buck_record()).status_code == 401
    for past_or_bad in ((datetime.now(UTC) - timedelta(days=1)).isoformat(), "2030-01-01T00:00:00"):
        bad = client.post(
            "/keys", headers=auth("admin"), json={"role": "curator", "expires_at": past_or_bad}
        )
        assert bad.status_code == 422, past_or_bad  # in the past, or without a time zone


def test_every_write_is_audited_and_only_admins_read_it(client: TestClient, auth: Auth) -> None:
    curator = _issue(client, auth, role="curator", name="registrar")
    made = client.post("/objects", headers=_bearer(curator), json=buck_record())
    assert made.status_code == 201
    client.delete(f"/objects/{made.json()['id']}", headers=_bearer(curator))
    client.post("/objects", json=buck_record())  # refused, recorded too
    client.get("/objects", headers=_bearer(curator))  # a read: not recorded
    client.post("/sparql", data={"query": "ASK { ?s ?p ?o }"}, headers=_bearer(curator))
    log = client.get("/audit", headers=auth("admin"), params={"key_id": curator["id"]})
    assert log.status_code == 200, log.text
    entries = log.json()["items"]
    assert [(e["method"], e["path"].split("/")[1], e["status"]) for e in entries] == [
        ("DELETE", "objects", 204),
        ("POST", "objects", 201),
    ]
    assert all(e["role"] == "curator" and e["key_id"] == curator["id"] for e in entries)
    stamps = [datetime.fromisoformat(e["at"]) for e in entries]
    assert stamps == sorted(stamps, reverse=True)
    assert abs(stamps[0] - datetime.now(UTC)) < timedelta(minutes=1)
    everyone = client.get("/audit", headers=auth("admin")).json()["items"]
    anonymous = [e for e in everyone if e["key_id"] is None]
    assert any(e["method"] == "POST" and e["status"] == 401 for e in anonymous)
    assert all(e["method"] in ("POST", "PUT", "PATCH", "DELETE") for e in everyone)
    assert client.get("/audit", headers=_bearer(curator)).status_code == 403
    assert client.get("/audit").status_code == 401
    assert "link" in client.get("/audit", headers=auth("admin")).headers
