"""Under what licence a download may be used: the ``Link: <licence>; rel="license"`` header
(RFC 8288; the ``license`` relation of RFC 4946) on every file the API serves."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan


def rights_of_scan(session: Session, scan: Scan) -> dict[str, Any] | None:
    """The scan's own rights; else those of an object it digitises (that the session's
    viewer may see), the first by id; None when neither says."""
    if scan.rights:
        return scan.rights
    records = session.scalars(
        select(HeritageObject.record)
        .join(ObjectScan, ObjectScan.object_id == HeritageObject.id)
        .where(ObjectScan.scan_id == scan.id)
        .order_by(HeritageObject.id)
    )
    return next((r["rights"] for r in records if r and r.get("rights")), None)


def licence_headers(rights: dict[str, Any] | None) -> dict[str, str]:
    """The ``Link`` header naming the licence, if there is one."""
    if not rights or not rights.get("licence"):
        return {}
    return {"Link": f'<{rights["licence"]}>; rel="license"'}
