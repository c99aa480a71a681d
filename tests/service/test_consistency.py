"""The consistency check finds what it is for: each kind of damage, made on purpose."""

from __future__ import annotations

from fastapi.testclient import TestClient

from ontology.namespaces import CRM
from service.access.levels import PUBLIC
from service.consistency import ConsistencyReport, check_consistency
from service.settings import Settings
from tests.service.test_graphs_in_store import _ingest_settled
from tests.service.test_objects import buck_record, create
from tests.service.test_scans import upload
from tests.support import meshes


def _check(client: TestClient, *, settled: bool = False) -> ConsistencyReport:
    state = client.app.state  # type: ignore[attr-defined]
    sync = state.graph_sync
    return check_consistency(
        sync.sessions, state.blobs, sync.datasets, state.settings.base_iri, settled=settled
    )


def test_a_sound_collection_passes_and_each_kind_of_damage_is_found(  # type: ignore[no-untyped-def]
    client: TestClient, auth, settings: Settings, tmp_path
) -> None:
    buck = create(client, auth, buck_record())
    vertices, faces = meshes.box_mesh()
    scan = upload(client, auth, meshes.write_ply(tmp_path / "box.ply", vertices, faces)).json()
    _ingest_settled(client, scan)  # the suite's shared worker may be ingesting it
    client.app.state.graph_sync.replay()  # type: ignore[attr-defined]  # as the sweeper would
    sound = _check(client)
    assert sound.ok, sound.lines()
    assert sound.counted["scans"] == 1 and sound.counted["graph subjects"] == 2

    public = client.app.state.graph_sync.datasets[PUBLIC]  # type: ignore[attr-defined]
    # a graph of the public dataset changed behind the service's back, one removed, one extra
    extra = f"{settings.base_iri}objects/never-was"
    public.put_graph(extra, f'<{extra}> <{CRM["P3_has_note"]}> "stray" .\n'.encode())
    public.put_graph(buck["iri"], f'<{buck["iri"]}> <{CRM["P3_has_note"]}> "edited" .\n'.encode())
    public.delete_graph(f"{settings.base_iri}scans/{scan['id']}")
    # the scan's file gone from the blob store, and a blob nobody refers to
    blob = client.app.state.blobs.path(scan["sha256"])  # type: ignore[attr-defined]
    blob.unlink()
    client.app.state.blobs.put_bytes(b"left by a killed job")  # type: ignore[attr-defined]

    damaged = _check(client)
    text = "\n".join(damaged.problems)
    assert f"scan {scan['id']}: its blob {scan['sha256']} is missing" in text
    assert f"dataset {PUBLIC}: graph <{buck['iri']}> is stale" in text
    assert f"dataset {PUBLIC}: no graph <{settings.base_iri}scans/{scan['id']}>" in text
    assert f"dataset {PUBLIC}: graph <{extra}> describes nothing it may" in text
    assert len(damaged.problems) == 4, damaged.lines()  # the other datasets are sound
    if client.get(f"/scans/{scan['id']}").json()["status"] == "pending":  # no worker took it
        settled = _check(client, settled=True)
        assert any("ingest" in p and "still queued" in p for p in settled.problems)
    assert [c for c in damaged.collectable if "referenced by no scan" in c]
