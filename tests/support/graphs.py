"""Compare, subject by subject, the graph a running service shows (its Turtle) with the
graph its triple store holds (counted through /sparql)."""

from __future__ import annotations

from dataclasses import dataclass

import httpx
from rdflib import Graph


@dataclass(frozen=True)
class GraphCount:
    kind: str  # "object" or "scan"
    iri: str
    api: int  # triples in GET {iri} as Turtle
    store: int  # triples in the store's graph of that name


def _pages(base_url: str, path: str) -> list[dict]:  # type: ignore[type-arg]
    items, offset = [], 0
    while True:
        page = httpx.get(f"{base_url}{path}", params={"limit": 100, "offset": offset}, timeout=30)
        page.raise_for_status()
        body = page.json()
        items += body["items"]
        offset += len(body["items"])
        if not body["items"] or offset >= body["total"]:
            return items


def stored_triples(base_url: str, graph_iri: str) -> int:
    answer = httpx.post(
        f"{base_url}/sparql",
        data={"query": f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{graph_iri}> {{ ?s ?p ?o }} }}"},
        headers={"Accept": "application/sparql-results+json"},
        timeout=30,
    )
    answer.raise_for_status()
    return int(answer.json()["results"]["bindings"][0]["n"]["value"])


def graph_counts(base_url: str, base_iri: str) -> list[GraphCount]:
    """Every object's and scan's triple count in the API and in the store."""
    counts = []
    for kind, path in (("object", "/objects"), ("scan", "/scans")):
        for item in _pages(base_url, path):
            turtle = httpx.get(
                f"{base_url}{path}/{item['id']}", headers={"Accept": "text/turtle"}, timeout=30
            )
            turtle.raise_for_status()
            iri = f"{base_iri}{path.strip('/')}/{item['id']}"
            api = len(Graph().parse(data=turtle.text, format="turtle"))
            counts.append(GraphCount(kind, iri, api, stored_triples(base_url, iri)))
    return counts
