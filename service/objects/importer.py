"""Bulk import of the collection spreadsheet (CSV): validate every row first, then import.

Columns (header names are matched loosely: case, spaces and '/' do not matter):
identifier (required), kind (default moulding), title, description, historical marks,
designer/maker (the maker), designer (who designed the form, when not the maker; a person
unless "designer kind" says group), dates ("1820", "1820-1825", "c. 1820",
"1820-05-01/1821"), material(s), technique(s), style, pattern names, motifs, cross section,
storage location, installation locations, made from (the identifier of the mould or buck).
Several values in one cell are separated by ';'. Terms may be given by label, alternative
label or slug.

Rows become objects with ids derived from their identifiers (UUID 5), so an interrupted import
can be run again: rows already imported with the same content are skipped.
"""

from __future__ import annotations

import csv
import io
import re
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import cache
from typing import Any, NamedTuple

from pydantic import ValidationError
from rdflib import Literal
from sqlalchemy import insert
from sqlalchemy.orm import Session, sessionmaker

from ontology.namespaces import HER, SKOS
from ontology.records import ObjectRecord
from ontology.vocabulary import load_vocabulary, made_from_kinds, scheme_iri
from service.access.inherit import record_access, refresh_scans
from service.db import utcnow
from service.graphs.kinds import OBJECT
from service.graphs.models import GraphOutbox
from service.graphs.sync import GraphSync
from service.objects.facets import ObjectFacet, facet_rows
from service.objects.models import HeritageObject, ObjectScan
from service.objects.repository import ObjectRepository
from service.objects.service import accession_of

IMPORT_NAMESPACE = uuid.UUID("6f1f5e7e-8d1c-4c56-9d43-2a3e1c0b5a11")
COLUMN_ALIASES = {
    "identifier": "identifier",
    "id": "identifier",
    "accession": "identifier",
    "accessionid": "identifier",
    "kind": "kind",
    "type": "kind",
    "title": "title",
    "description": "description",
    "historicalmarks": "historical_marks",
    "marks": "historical_marks",
    "designermaker": "maker",
    "maker": "maker",
    "designer": "designer",
    "designerkind": "designer_kind",
    "makerkind": "maker_kind",
    "dates": "dates",
    "date": "dates",
    "material": "materials",
    "materials": "materials",
    "technique": "techniques",
    "techniques": "techniques",
    "style": "style",
    "patternnames": "patterns",
    "patterns": "patterns",
    "pattern": "patterns",
    "motifs": "motifs",
    "motif": "motifs",
    "crosssection": "cross_section",
    "storagelocation": "storage_location",
    "installationlocations": "installation_locations",
    "installationlocation": "installation_locations",
    "madefrom": "made_from",
}
FACETS = {
    "kind": "object-types",
    "materials": "materials",
    "techniques": "techniques",
    "style": "styles",
    "patterns": "patterns",
    "motifs": "motifs",
    "cross_section": "cross-sections",
}
_DATE = r"\d{4}(?:-\d{2}(?:-\d{2})?)?"
_DATE_RANGE = re.compile(rf"^(?:c\.?\s*|circa\s+)?({_DATE})(?:\s*(?:-|–|/|to)\s*({_DATE}))?$", re.I)


class RowProblem(NamedTuple):
    line: int  # 1-based line in the file (the header is line 1)
    column: str | None
    message: str

    def __str__(self) -> str:
        where = f"line {self.line}" + (f", {self.column}" if self.column else "")
        return f"{where}: {self.message}"


@dataclass
class ImportPlan:
    rows: list[tuple[int, str, ObjectRecord]] = field(default_factory=list)  # line, id, record
    problems: list[RowProblem] = field(default_factory=list)
    unchanged: int = 0  # already in the collection as they are (a resumed import)

    @property
    def ok(self) -> bool:
        return not self.problems


class ImportResult(NamedTuple):
    created: int
    unchanged: int
    graphs_pending: int


def object_id_for(identifier: str) -> str:
    return str(uuid.uuid5(IMPORT_NAMESPACE, identifier))


@cache
def _term_index() -> dict[str, dict[str, str]]:
    """facet scheme -> lower-cased label / alt label / slug -> slug."""
    graph = load_vocabulary()
    index: dict[str, dict[str, str]] = {}
    for scheme in set(FACETS.values()):
        terms: dict[str, str] = {}
        for concept in graph.subjects(SKOS.inScheme, scheme_iri(scheme)):
            slug = str(concept).removeprefix(str(HER))
            terms[slug] = slug
            for label_property in (SKOS.prefLabel, SKOS.altLabel):
                for label in graph.objects(concept, label_property):
                    if isinstance(label, Literal):
                        terms[str(label).strip().lower()] = slug
        index[scheme] = terms
    return index


def _column_key(header: str) -> str | None:
    return COLUMN_ALIASES.get(re.sub(r"[^a-z]", "", header.lower()))


def _split(cell: str) -> list[str]:
    return [part.strip() for part in cell.split(";") if part.strip()]


def read_rows(
    text: io.TextIOBase | Iterable[str],
) -> tuple[list[str], Iterator[tuple[int, dict[str, str]]]]:
    """The recognised columns and (line number, {column: cell}) for each data row."""
    reader = csv.reader(text)
    header = next(reader, None)
    if header is None:
        raise ValueError("the file is empty")
    keys = [_column_key(h) for h in header]
    if "identifier" not in keys:
        raise ValueError("the header has no 'identifier' column")

    def rows() -> Iterator[tuple[int, dict[str, str]]]:
        for row in reader:
            if not any(cell.strip() for cell in row):
                continue
            cells = {k: v.strip() for k, v in zip(keys, row, strict=False) if k and v.strip()}
            yield reader.line_num, cells

    return [h for h, k in zip(header, keys, strict=True) if k is None], rows()


def _record_from_cells(
    cells: dict[str, str], line: int, problems: list[RowProblem]
) -> dict[str, Any] | None:
    terms = _term_index()
    before = len(problems)

    def term(column: str, value: str) -> str | None:
        slug = terms[FACETS[column]].get(value.lower())
        if slug is None:
            problems.append(RowProblem(line, column, f"unknown {FACETS[column]} term {value!r}"))
        return slug

    identifier = cells.get("identifier", "")
    data: dict[str, Any] = {
        "kind": term("kind", cells.get("kind", "moulding")),
        "title": cells.get("title") or (cells.get("description", "")[:120] or identifier),
        "identifiers": [{"value": identifier}],
    }
    for column in ("description", "historical_marks", "storage_location"):
        if column in cells:
            data[column] = cells[column]
    for column in ("materials", "techniques", "patterns", "motifs"):
        if column in cells:
            data[column] = [term(column, v) for v in _split(cells[column])]
    for column in ("style", "cross_section"):
        if column in cells:
            data[column] = term(column, cells[column])
    if "installation_locations" in cells:
        data["installation_locations"] = _split(cells["installation_locations"])
    if "maker" in cells:
        data["maker"] = {"name": cells["maker"], "kind": cells.get("maker_kind", "group")}
    if "designer" in cells:
        data["designer"] = {"name": cells["designer"], "kind": cells.get("designer_kind", "person")}
    if "dates" in cells:
        match = _DATE_RANGE.match(cells["dates"])
        if match is None:
            problems.append(
                RowProblem(
                    line,
                    "dates",
                    f"cannot read the date {cells['dates']!r}; "
                    "write 1820, 1820-1825 or 1820-05-01/1821",
                )
            )
        else:
            data["production_date"] = {"begin": match[1], "end": match[2] or match[1]}
    return data if len(problems) == before else None


def plan_import(session: Session, text: io.TextIOBase | Iterable[str]) -> ImportPlan:
    """Check every row (terms, dates, references, duplicates) without writing anything."""
    plan = ImportPlan()
    try:
        unknown_columns, rows = read_rows(text)
    except (ValueError, csv.Error) as exc:
        plan.problems.append(RowProblem(1, None, str(exc)))
        return plan
    for header in unknown_columns:
        plan.problems.append(RowProblem(1, header, "unknown column"))
    parsed: list[tuple[int, dict[str, Any], str | None]] = []
    seen: dict[str, int] = {}
    try:
        for line, cells in rows:
            identifier = cells.get("identifier")
            if not identifier:
                plan.problems.append(RowProblem(line, "identifier", "missing"))
                continue
            if identifier in seen:
                plan.problems.append(
                    RowProblem(
                        line, "identifier", f"{identifier!r} is already on line {seen[identifier]}"
                    )
                )
                continue
            seen[identifier] = line
            data = _record_from_cells(cells, line, plan.problems)
            if data is not None:
                parsed.append((line, data, cells.get("made_from")))
    except csv.Error as exc:
        plan.problems.append(RowProblem(0, None, f"the CSV is malformed: {exc}"))
        return plan

    repo = ObjectRepository(session)
    existing = repo.by_accession(seen)
    referenced = repo.by_accession({ref for _, _, ref in parsed if ref and ref not in seen})
    kinds = {d["identifiers"][0]["value"]: d["kind"] for _, d, _ in parsed}  # as built above
    kinds |= {k: o.kind for k, o in referenced.items()}
    for line, data, made_from in parsed:
        if made_from:
            if made_from not in kinds:
                plan.problems.append(
                    RowProblem(
                        line, "made_from", f"no object {made_from!r} in this file or the collection"
                    )
                )
                continue
            allowed = made_from_kinds(data["kind"] or "")
            if allowed and kinds[made_from] not in allowed:  # the shapes' production chain
                plan.problems.append(
                    RowProblem(
                        line,
                        "made_from",
                        f"a {data['kind']} is made from a {' or '.join(sorted(allowed))}, but "
                        f"{made_from!r} is a {kinds[made_from]}",
                    )
                )
                continue
            data["made_from"] = (
                object_id_for(made_from) if made_from in seen else referenced[made_from].id
            )
        try:
            record = ObjectRecord.model_validate(data)
        except ValidationError as exc:
            for error in exc.errors():
                column = ".".join(str(p) for p in error["loc"]) or None
                plan.problems.append(RowProblem(line, column, error["msg"]))
            continue
        identifier = accession_of(record)
        current = existing.get(identifier)
        if current is not None:
            if current.record == _dump(record):
                plan.unchanged += 1
            else:
                plan.problems.append(
                    RowProblem(
                        line,
                        "identifier",
                        f"{identifier!r} is already in the collection with other data",
                    )
                )
            continue
        plan.rows.append((line, object_id_for(identifier), record))
    plan.rows.sort(key=lambda row: _depth(row[2], {r[1]: r[2] for r in plan.rows}))
    return plan


def _depth(record: ObjectRecord, by_id: dict[str, ObjectRecord]) -> int:
    """How many production steps precede this object within the import (bucks first)."""
    depth, current = 0, record
    while current.made_from in by_id and depth < 10:
        current, depth = by_id[current.made_from], depth + 1
    return depth


def _dump(record: ObjectRecord) -> dict[str, Any]:
    return record.model_dump(mode="json", exclude_defaults=True)


def _access_columns(record: ObjectRecord) -> dict[str, Any]:
    access = record_access(record)
    return {"access_level": access.level, "public_from": access.public_from}


def run_import(
    sessions: sessionmaker[Session],
    sync: GraphSync,
    plan: ImportPlan,
    *,
    batch_size: int = 1000,
    progress: Callable[[int], None] | None = None,
) -> ImportResult:
    """Write a checked plan in batches: each batch one transaction, its graphs one store
    request. The store loads a batch while the next one is prepared (the two use different
    cores)."""
    if not plan.ok:
        raise ValueError("the plan has problems; fix them before importing")
    pending = 0
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="graph-load") as loader:
        loading: Future[bool] | None = None
        loading_size = 0
        for start in range(0, len(plan.rows), batch_size):
            batch = plan.rows[start : start + batch_size]
            _insert_batch(sessions, batch)
            ids, nquads = sync.new_graphs((object_id, record) for _, object_id, record in batch)
            if loading is not None:
                pending += 0 if loading.result() else loading_size
                if progress is not None:
                    progress(loading_size)
            loading, loading_size = loader.submit(sync.store_new, ids, nquads), len(batch)
        if loading is not None:
            pending += 0 if loading.result() else loading_size
            if progress is not None:
                progress(loading_size)
    return ImportResult(len(plan.rows), plan.unchanged, pending)


def _insert_batch(
    sessions: sessionmaker[Session], batch: list[tuple[int, str, ObjectRecord]]
) -> None:
    now = utcnow()
    with sessions() as session:
        session.execute(
            insert(HeritageObject),
            [
                {
                    "id": object_id,
                    "kind": r.kind,
                    "title": r.title,
                    "accession_id": accession_of(r),
                    "made_from_id": r.made_from,
                    "record": _dump(r),
                    "version": 1,
                    "created_at": now,
                    "updated_at": now,
                    # a Core insert skips the flush that derives it (service.access.inherit)
                    **_access_columns(r),
                }
                for _, object_id, r in batch
            ],
        )
        # a Core insert skips the flush that derives them too (service.objects.facets)
        facets = [row for _, object_id, r in batch for row in facet_rows(object_id, r)]
        if facets:
            session.execute(insert(ObjectFacet), facets)
        links = [
            {"object_id": object_id, "scan_id": link.scan}
            for _, object_id, r in batch
            for link in r.scans
        ]
        if links:
            session.execute(insert(ObjectScan), links)
            refresh_scans(session, [link["scan_id"] for link in links])  # they inherit
        session.execute(
            insert(GraphOutbox),
            [
                {"subject_kind": OBJECT, "subject_id": object_id, "attempts": 0, "created_at": now}
                for _, object_id, _ in batch
            ],
        )
        session.commit()
