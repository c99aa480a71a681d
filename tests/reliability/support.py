"""The consistency check as the fault suite asks it, after a fault and the recovery."""

from __future__ import annotations

from service.app import make_graph_sync
from service.blobs import BlobStore
from service.consistency import ConsistencyReport, check_consistency
from service.scans.repository import ScanRepository
from service.settings import Settings


def consistency(
    settings: Settings, *, settled: bool = True, graphs: bool = True
) -> ConsistencyReport:
    sync = make_graph_sync(settings)
    try:
        # what the sweeper does past its grace period (workers leave their graph changes to
        # it): here now, rather than waiting for it
        sync.replay()
        return check_consistency(
            sync.sessions, BlobStore(settings.blob_root), sync.datasets, settings.base_iri,
            settled=settled, graphs=graphs,
        )  # fmt: skip
    finally:
        for store in sync.datasets.values():
            store.close()


def assert_consistent(settings: Settings, *, collect: bool = False) -> ConsistencyReport:
    """No problem; with ``collect``, what is collectable goes with `heritage blobs gc` and
    nothing else does."""
    report = consistency(settings)
    assert report.ok, "\n".join(report.lines())
    if collect:
        sync = make_graph_sync(settings)
        blobs = BlobStore(settings.blob_root)

        def in_use(hashes: set[str]) -> set[str]:
            with sync.sessions() as session:
                return ScanRepository(session).hashes_in_use(hashes)

        def live() -> set[str]:
            with sync.sessions() as session:
                return ScanRepository(session).live_search_meshes()

        blobs.collect_garbage(in_use, older_than_seconds=0, live_queries=live)
        after = consistency(settings, graphs=False)  # the collection touched only blobs
        assert after.ok and not after.collectable, "\n".join(after.lines())
        return after
    return report
