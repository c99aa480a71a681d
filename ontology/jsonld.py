"""JSON-LD a person can read: graphs compacted with the service's published context.

The context (``context.jsonld``) names the CRM terms the records use, following Linked Art's
names where Linked Art means the same CRM term (``identified_by`` is P1, ``classified_as``
P2, ``shows`` P65, ``_label`` rdfs:label, ...). The service serves it at
``{base}context.jsonld``, and compacted documents refer to it by that URL, so any JSON-LD
processor expands them to exactly the triples of the Turtle representation.
"""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files
from typing import Any

from rdflib import Graph

__all__ = ["EXPANDED_PROFILE", "compacted", "load_context"]

#: The JSON-LD profile a client names to get the expanded form instead.
EXPANDED_PROFILE = "http://www.w3.org/ns/json-ld#expanded"


@cache
def _context_text() -> str:
    return files("ontology").joinpath("context.jsonld").read_text(encoding="utf-8")


def load_context() -> dict[str, Any]:
    """The context document, ``{"@context": {...}}`` (a fresh copy)."""
    document: dict[str, Any] = json.loads(_context_text())
    return document


def compacted(graph: Graph, context_url: str) -> bytes:
    """``graph`` as compacted JSON-LD whose ``@context`` is ``context_url`` (where the
    context document is published)."""
    text = graph.serialize(format="json-ld", context=load_context()["@context"], auto_compact=True)
    document = json.loads(text)
    document["@context"] = context_url
    return json.dumps(document, ensure_ascii=False, indent=2).encode("utf-8")
