"""Every mapped class, imported once so the metadata (and Alembic) sees all tables."""

from service.assignments.models import AttributeAssignment
from service.graphs.models import GraphOutbox
from service.jobs.models import Job, JobFile
from service.keys.models import ApiKey
from service.objects.facets import ObjectFacet
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan
from service.similarity.models import ScanFeatures

__all__ = [
    "AttributeAssignment",
    "ApiKey",
    "GraphOutbox",
    "HeritageObject",
    "Job",
    "JobFile",
    "ObjectFacet",
    "ObjectScan",
    "Scan",
    "ScanFeatures",
]
