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
from typing import Any

import pyoxigraph as ox
from rdflib import Literal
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
from service.sparql.formats import TSV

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
    graphs: bool = True,
) -> ConsistencyReport:
    """``datasets``: the store's datasets by audience level. ``settled``: no work is expected
    to be under way, so every job must have ended and every graph change reached the store;
    unsettled, unfinished work and pending changes are not problems (the sweeper and the
    outbox finish them). Without ``graphs`` the store's content is not compared (the rest is
    a few queries; the graphs are every subject's, built and read back)."""
    report = ConsistencyReport()
    with sessions() as session:
        _check_blobs(session, blobs, report)
        _check_jobs(session, report, settled=settled)
        _check_graphs(session, datasets if graphs else {}, base, report, settled=settled)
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
    waiting = {graph_iri(base, kind, subject_id) for kind, subject_id, _ in pending}
    subjects = [
        (kind, subject_id)
        for kind, model in _SUBJECT_MODELS.items()
        for subject_id in session.scalars(select(model.id))
    ]
    report.counted["graph subjects"] = len(subjects)
    for level, store in sorted(datasets.items()):
        expected = _expected_quads(session, base, subjects, level)
        held = _held_quads(store, base)
        for iri in sorted(set(expected) | set(held)):
            if iri in waiting:
                continue  # reported above when it matters
            if iri not in held:
                report.problems.append(f"dataset {level}: no graph {iri}")
            elif iri not in expected:
                report.problems.append(f"dataset {level}: graph {iri} describes nothing it may")
            elif held[iri] != expected[iri]:
                missing, extra = expected[iri] - held[iri], held[iri] - expected[iri]
                example = " ".join(min(missing or extra)[1:])
                report.problems.append(
                    f"dataset {level}: graph {iri} is stale: {len(missing)} triple(s) missing, "
                    f"{len(extra)} extra, e.g. {example}"
                )


Quads = dict[str, set[tuple[str, str, str, str]]]


def _by_graph(quads: Iterable[Any]) -> Quads:
    grouped: Quads = {}
    for graph, subject, predicate, obj in quads:
        grouped.setdefault(graph, set()).add((graph, subject, predicate, obj))
    return grouped


def _expected_quads(
    session: Session, base: str, subjects: list[tuple[str, str]], level: int
) -> Quads:
    """The graphs the dataset should hold, as Oxigraph keeps them: loaded into an in-memory
    store of its own, so a literal comes back in the form the server gives (it keeps an
    xsd:nonNegativeInteger as an xsd:integer, for one)."""
    scratch = ox.Store()
    for kind, subject_id in subjects:
        graph = build_graph(session, base, kind, subject_id, level)
        if graph is not None:
            iri = ox.NamedNode(graph_iri(base, kind, subject_id))
            data = graph.serialize(format="nt", encoding="utf-8")
            scratch.bulk_load(data, format=ox.RdfFormat.N_TRIPLES, to_graph=iri)
    return _by_graph(
        (str(q.graph_name), str(q.subject), str(q.predicate), str(q.object)) for q in scratch
    )


def _held_quads(store: TripleStore, base: str) -> Quads:
    """Every quad of the dataset's graphs under ``base``, in one query."""
    answer = store.query(
        "SELECT ?g ?s ?p ?o WHERE { GRAPH ?g { ?s ?p ?o } "
        f"FILTER(STRSTARTS(STR(?g), {Literal(base).n3()}) && ?g != <{VOCABULARY_GRAPH}>) }}",
        accept=TSV,
    )
    rows = ox.parse_query_results(answer.content, format=ox.QueryResultsFormat.TSV)
    assert isinstance(rows, ox.QuerySolutions)
    return _by_graph((str(r["g"]), str(r["s"]), str(r["p"]), str(r["o"])) for r in rows)
