from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field, model_validator

from ontology.mapping import assignment_iri
from service.assignments.models import AttributeAssignment, ReviewStatus

Facet = Literal["patterns", "motifs", "style", "kind"]

#: Bounds of a guess's evidence (a vote of at most this many neighbours and terms).
MAX_EVIDENCE_NEIGHBOURS = 100
MAX_EVIDENCE_VOTES = 32
#: Longer terms are left out of a vote's evidence (a record's slugs have no bound of their own)
MAX_EVIDENCE_TERM = 500


class VoteShare(BaseModel):
    """One term's share of the neighbours' vote."""

    term: str = Field(min_length=1, max_length=MAX_EVIDENCE_TERM)
    share: float = Field(ge=0.0, le=1.0, description="Rank-weighted share of the vote")
    confidence: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="The calibrated confidence of the term (absent where the facet has no "
        "calibration map: the share is then the confidence)",
    )


class NeighbourEvidence(BaseModel):
    """A labelled scan that voted: how far it was, and what it carries for the facet."""

    scan_id: str = Field(min_length=1, max_length=36)
    distance: float = Field(ge=0.0, allow_inf_nan=False)
    terms: list[str] = Field(default_factory=list, max_length=MAX_EVIDENCE_VOTES)


class Evidence(BaseModel):
    """What a curator reviewing a guess needs beside the term: the whole vote, the
    neighbours with their distances, and which version of the method made it."""

    votes: list[VoteShare] = Field(default_factory=list, max_length=MAX_EVIDENCE_VOTES)
    neighbours: list[NeighbourEvidence] = Field(
        default_factory=list, max_length=MAX_EVIDENCE_NEIGHBOURS
    )
    method_version: str | None = Field(default=None, max_length=64)
    calibration: str | None = Field(
        default=None,
        max_length=200,
        description="The calibration map that scored the confidence, and what it was fitted on",
    )


class NeighbourEvidenceOut(NeighbourEvidence):
    best_view: str = Field(description="The neighbour's best view (a PNG)")
    scan: str = Field(description="The neighbour scan")


class EvidenceOut(Evidence):
    neighbours: list[NeighbourEvidenceOut] = Field(default_factory=list)  # type: ignore[assignment]

    @classmethod
    def of(cls, stored: dict | None, unseen: frozenset[str] = frozenset()) -> EvidenceOut:
        evidence = Evidence.model_validate(stored or {})
        return cls(
            votes=evidence.votes,
            method_version=evidence.method_version,
            calibration=evidence.calibration,
            neighbours=[
                NeighbourEvidenceOut(
                    **n.model_dump(),
                    best_view=f"/scans/{n.scan_id}/views/best.png",
                    scan=f"/scans/{n.scan_id}",
                )
                for n in evidence.neighbours
                if n.scan_id not in unseen
            ],
        )


class AssignmentIn(BaseModel):
    """A guess to record: about an object, or about a scan not yet described."""

    object_id: str | None = None
    scan_id: str | None = None
    facet: Facet
    term: str = Field(description="A slug of the facet's vocabulary scheme")
    confidence: float = Field(ge=0.0, le=1.0)
    method: str = Field(min_length=1, max_length=64)
    neighbours: list[str] = Field(
        default_factory=list, max_length=MAX_EVIDENCE_NEIGHBOURS, description="Scan ids that voted"
    )
    evidence: Evidence = Field(default_factory=Evidence)

    @model_validator(mode="after")
    def _one_target(self) -> AssignmentIn:
        if (self.object_id is None) == (self.scan_id is None):
            raise ValueError("give exactly one of object_id and scan_id")
        return self


class AssignmentOut(BaseModel):
    id: str
    iri: str
    object_id: str | None
    scan_id: str | None
    facet: Facet
    term: str
    confidence: float
    method: str
    neighbours: list[str]
    evidence: EvidenceOut
    status: ReviewStatus
    created_at: datetime
    reviewed_at: datetime | None

    @classmethod
    def of(
        cls, a: AttributeAssignment, *, base: str, unseen: frozenset[str] = frozenset()
    ) -> AssignmentOut:
        """``unseen``: scans the viewer may not see, left out of the neighbours."""
        return cls(
            id=a.id,
            iri=str(assignment_iri(base, a.id)),
            object_id=a.object_id,
            scan_id=a.scan_id,
            facet=a.facet,  # type: ignore[arg-type]  # the column holds a Facet
            term=a.term,
            confidence=a.confidence,
            method=a.method,
            neighbours=[n for n in a.neighbours if n not in unseen],
            evidence=EvidenceOut.of(a.evidence, unseen),
            status=ReviewStatus(a.status),
            created_at=a.created_at,
            reviewed_at=a.reviewed_at,
        )
