from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel

from ontology.mapping import object_iri
from ontology.records import ObjectRecord
from service.objects.models import HeritageObject


class ObjectOut(BaseModel):
    id: str
    iri: str
    version: int
    record: ObjectRecord
    created_at: datetime
    updated_at: datetime
    rdf_synced: bool | None = None  # after a write: did the triple store take it at once?
    links: dict[str, str]

    @classmethod
    def of(
        cls,
        obj: HeritageObject,
        record: ObjectRecord,
        *,
        base: str,
        rdf_synced: bool | None = None,
    ) -> ObjectOut:
        """``record``: the object's record as its viewer may see it (`ObjectService.shown`)."""
        links = {"self": f"/objects/{obj.id}"}
        if record.made_from:  # as its viewer may see it: a hidden source is not linked
            links["made_from"] = f"/objects/{record.made_from}"
        return cls(
            id=obj.id,
            iri=str(object_iri(base, obj.id)),
            version=obj.version,
            record=record,
            created_at=obj.created_at,
            updated_at=obj.updated_at,
            rdf_synced=rdf_synced,
            links=links,
        )

    def as_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json", exclude_none=True)


class ObjectPage(BaseModel):
    items: list[ObjectOut]
    total: int
    limit: int
    offset: int
