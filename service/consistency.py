"""Rows against blobs against graphs against jobs: what `heritage check` and the fault suite
ask after a crash, a kill or an outage.

Problems are what a user would lose or trip over: a row whose file is gone, a job that will
never end, a scan left pending, a graph the store lacks or holds stale, a graph of nothing.
Collectable is what a crash may leave and `heritage blobs gc` removes: a blob nothing refers
to, a stray staging file, a search's mesh no live job will read.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from rdflib import XSD, Graph, Literal
from rdflib.compare import graph_diff, isomorphic, to_isomorphic
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from service.assignments.models import AttributeAssignment
from service.blobs import BlobStore
from service.graphs.build import build_graph
from service.graphs.kinds import ASSIGNMENT, OBJECT, SCAN, VOCABULARY_GRAPH, graph_iri
from service.graphs.models import GraphOutbox
from service.jobs.kinds import INGEST
from service.jobs.models import Job, JobFile, JobStatus
from service.objects.models import HeritageObject
from service.rdf.store import TripleStore
from service.scans.models import Scan, ScanStatus
from service.scans.repository import ScanRepository

_TERMINAL = {JobStatus.succeeded, JobStatus.failed, JobStatus.cancelled}
_SUBJECT_MODELS: dict[str, type[HeritageObject | Scan | AttributeAssignment]] = {
    OBJECT: HeritageObject,
    SCAN: Scan,
    ASSIGNMENT: AttributeAssignment,
}


@dataclass
class ConsistencyReport:
    problems: list[str] = field(default_factory=list)
    collectable: list[str] = field(default_factory=list)
    counted: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        counts = ", ".join(f"{n} {what}" for what, n in self.counted.items())
        return [
            f"checked {counts}",
            *(f"problem: {p}" for p in self.problems),
            *(f"collectable: {c}" for c in self.collectable),
            f"{len(self.problems)} problem(s), {len(self.collectable)} collectable",
        ]


def check_consistency(
    sessions: sessionmaker[Session],
    blobs: BlobStore,
    datasets: dict[int, TripleStore],
    base: str,
    *,
    settled: bool = True,
) -> ConsistencyReport:
    """``datasets``: the store's datasets by audience level. ``settled``: no work is expected
    to be under way, so every job must have ended and every graph change reached the store;
    unsettled, unfinished work and pending changes are not problems (the sweeper and the
    outbox finish them)."""
    report = ConsistencyReport()
    with sessions() as session:
        _check_blobs(session, blobs, report)
        _check_jobs(session, report, settled=settled)
        _check_graphs(session, datasets, base, report, settled=settled)
    return report


def _check_blobs(session: Session, blobs: BlobStore, report: ConsistencyReport) -> None:
    referenced: dict[str, int] = {}
    for scan_id, sha, size in session.execute(select(Scan.id, Scan.sha256, Scan.size_bytes)):
        referenced[sha] = size
        _expect_blob(blobs, sha, size, f"scan {scan_id}", report)
    for job_id, name, sha, size in session.execute(
        select(JobFile.job_id, JobFile.name, JobFile.sha256, JobFile.size_bytes)
    ):
        referenced[sha] = size
        _expect_blob(blobs, sha, size, f"job {job_id} file {name}", report)
    stored = dict(blobs.stored())
    report.counted |= {"blobs": len(stored), "referenced blobs": len(referenced)}
    for sha in sorted(set(stored) - set(referenced)):
        report.collectable.append(f"blob {sha} is referenced by no scan or job file")
    for stray in sorted(blobs.staging_dir.iterdir()):
        report.collectable.append(f"staging file {stray.name} (an upload that did not finish)")
    queries = blobs.root / "queries"
    live = ScanRepository(session).live_search_meshes()
    for path in sorted(queries.iterdir()) if queries.is_dir() else []:
        if path.name not in live:
            report.collectable.append(f"search mesh {path.name} no live search will read")


def _expect_blob(
    blobs: BlobStore, sha: str, size: int, owner: str, report: ConsistencyReport
) -> None:
    path = blobs.path(sha)
    if not path.is_file():
        report.problems.append(f"{owner}: its blob {sha} is missing")
    elif path.stat().st_size != size:
        report.problems.append(
            f"{owner}: its blob {sha} holds {path.stat().st_size} bytes, the row says {size}"
        )


def _check_jobs(session: Session, report: ConsistencyReport, *, settled: bool) -> None:
    jobs = list(session.scalars(select(Job)))
    report.counted["jobs"] = len(jobs)
    for job in jobs:
        if settled and job.status not in _TERMINAL:  # unsettled, the sweeper retries it
            report.problems.append(
                f"job {job.id} ({job.kind}) is still {job.status} after {job.attempts} attempt(s)"
            )
        if job.attempts > job.max_attempts:
            report.problems.append(
                f"job {job.id} ({job.kind}) ran {job.attempts} times, past its {job.max_attempts}"
            )
        if job.status == JobStatus.succeeded and (job.result is None or job.finished_at is None):
            report.problems.append(f"job {job.id} ({job.kind}) succeeded without a result")
        if job.status in (JobStatus.failed, JobStatus.cancelled) and job.files:
            report.problems.append(f"job {job.id} ({job.kind}) is {job.status} but kept files")
    scans = list(session.execute(select(Scan.id, Scan.status)))
    report.counted["scans"] = len(scans)
    ingesting = {
        scan_id
        for scan_id, status in session.execute(
            select(Job.scan_id, Job.status).where(Job.kind == INGEST.name)
        )
        if status not in _TERMINAL
    }
    for scan_id, status in scans:
        if status == ScanStatus.pending and scan_id not in ingesting:
            report.problems.append(f"scan {scan_id} is pending and no ingest of it is under way")


def _check_graphs(
    session: Session,
    datasets: dict[int, TripleStore],
    base: str,
    report: ConsistencyReport,
    *,
    settled: bool,
) -> None:
    pending = {
        (entry.subject_kind, entry.subject_id, entry.dead_at is not None)
        for entry in session.scalars(select(GraphOutbox))
    }
    for kind, subject_id, dead in sorted(pending):
        if dead:
            report.problems.append(f"{kind} {subject_id}: the store refused its graph (dead)")
        elif settled:
            report.problems.append(f"{kind} {subject_id}: its graph change never reached the store")
    waiting = {(kind, subject_id) for kind, subject_id, _ in pending}
    subjects = [
        (kind, subject_id)
        for kind, model in _SUBJECT_MODELS.items()
        for subject_id in session.scalars(select(model.id))
    ]
    report.counted["graph subjects"] = len(subjects)
    for level, store in sorted(datasets.items()):
        stored = set(_graph_names(store, base))
        expected: set[str] = set()
        for kind, subject_id in subjects:
            graph = build_graph(session, base, kind, subject_id, level)
            if graph is None:
                continue
            iri = graph_iri(base, kind, subject_id)
            expected.add(iri)
            if (kind, subject_id) in waiting:
                continue  # reported above when it matters
            held = store.get_graph(iri) if iri in stored else None
            if held is None:
                report.problems.append(f"dataset {level}: no graph for {kind} {subject_id}")
            elif not isomorphic(held, _as_stored(graph)):
                report.problems.append(
                    f"dataset {level}: {kind} {subject_id} has a stale graph "
                    f"({_difference(held, graph)})"
                )
        for iri in sorted(stored - expected - {VOCABULARY_GRAPH}):
            if not _names_waiting(iri, waiting, base):
                report.problems.append(f"dataset {level}: graph {iri} describes nothing it may")


def _graph_names(store: TripleStore, base: str) -> Iterable[str]:
    rows = store.select("SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } }")
    for row in rows:
        iri = row.get("g", {}).get("value", "")
        if iri.startswith(base):
            yield iri


def _names_waiting(iri: str, waiting: set[tuple[str, str]], base: str) -> bool:
    return any(graph_iri(base, kind, subject_id) == iri for kind, subject_id in waiting)


def _difference(held: Graph, expected: Graph) -> str:
    _, extra, missing = graph_diff(to_isomorphic(held), to_isomorphic(_as_stored(expected)))
    examples = [f"{t[1].n3()} {t[2].n3()}" for t in [*list(missing)[:1], *list(extra)[:1]]]
    return f"{len(missing)} triple(s) missing, {len(extra)} extra: {'; '.join(examples)}"


#: Oxigraph keeps an integer of a derived type (xsd:nonNegativeInteger, xsd:int, ...) as an
#: xsd:integer, and gives it back so (seen with Oxigraph 0.5.13); the same value, not a change
_INTEGER_TYPES = {
    XSD[name]
    for name in (
        "nonNegativeInteger", "positiveInteger", "nonPositiveInteger", "negativeInteger",
        "long", "int", "short", "byte", "unsignedLong", "unsignedInt", "unsignedShort",
        "unsignedByte",
    )
}  # fmt: skip


def _as_stored(graph: Graph) -> Graph:
    stored = Graph()
    for s, p, o in graph:
        if isinstance(o, Literal) and o.datatype in _INTEGER_TYPES:
            o = Literal(str(o), datatype=XSD.integer)
        stored.add((s, p, o))
    return stored
