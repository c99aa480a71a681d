"""Records for the ontology tests: a full one, a minimal one and deterministic varied ones."""

from __future__ import annotations

import random
import string
from typing import Any

from ontology.records import ObjectRecord
from ontology.vocabulary import concepts_in

BASE = "http://127.0.0.1:8000/"

FULL: dict[str, Any] = {
    "kind": "moulding",
    "title": "Egg and dart cornice, drawing room",
    "identifiers": [
        {"value": "GJS-C-001"},
        {"value": "J/7", "type": "old stock number"},
        {"value": "cornice.ply", "type": "filename"},
    ],
    "description": "A run of cornice.",
    "historical_marks": "pencilled 'No. 7' on the back",
    "maker": {"name": "George Jackson and Sons", "kind": "group"},
    "production_date": {"begin": "1820-05-01", "end": "1821"},
    "techniques": ["casting", "running"],
    "materials": ["plaster", "composition-plaster"],
    "style": "regency",
    "patterns": ["egg-and-dart", "bead-and-reel"],
    "motifs": ["egg", "dart"],
    "cross_section": "ovolo",
    "storage_location": "Store B, bay 4",
    "installation_locations": ["No. 7 Royal Crescent, Bath", "Regency Town House, Hove"],
    "made_from": "mould-1",
    "scans": [
        {"scan": "scan-2", "device": "Breuckmann smartSCAN", "date": "2015-06-01"},
        {"scan": "scan-1"},
    ],
}
MINIMAL: dict[str, Any] = {"kind": "buck", "title": "Buck", "identifiers": [{"value": "GJS-B-001"}]}

# Names with distinct slugs: names that slug alike denote one shared place or agent.
PLACES = ["Store A", "Store B, bay 4", "Brighton Pavilion", "Zürich Oper", "東京", "No. 7"]
PEOPLE = ["George Jackson", "Ann Smith", "Ōno Tarō", "J. Bloggs & Co."]


def full_record() -> ObjectRecord:
    return ObjectRecord.model_validate(FULL)


def minimal_record() -> ObjectRecord:
    return ObjectRecord.model_validate(MINIMAL)


def _partial_date(rng: random.Random, year: int) -> str:
    return rng.choice([f"{year}", f"{year}-{rng.randint(1, 12):02d}", f"{year}-02-28"])


def _slugs(rng: random.Random, scheme: str, most: int) -> list[str]:
    # Mostly vocabulary slugs, sometimes an unknown one: mapping must not depend on the vocabulary.
    known = sorted(concepts_in(scheme))
    picked = rng.sample(known, rng.randint(0, min(most, len(known))))
    if rng.random() < 0.2:
        picked.append("unknown-" + "".join(rng.choices(string.ascii_lowercase, k=5)))
    return picked


def _text(rng: random.Random, lines: bool = False) -> str:
    """One line of text (a title, a name); with ``lines``, line breaks too (a description):
    records refuse control characters elsewhere (ontology.records)."""
    alphabet = string.ascii_letters + string.digits + " ,.'\"-/#éü—東" + ("\n" if lines else "")
    return "x" + "".join(rng.choices(alphabet, k=rng.randint(0, 40))).strip()


def varied_record(seed: int) -> ObjectRecord:
    """A record with a seeded random choice of every field (deterministic per seed)."""
    rng = random.Random(seed)
    maybe = lambda p=0.5: rng.random() < p  # noqa: E731
    year = rng.randint(1700, 2020)
    record: dict[str, object] = {
        "kind": rng.choice(sorted(concepts_in("object-types"))),
        "title": _text(rng),
        "identifiers": [
            {"value": _text(rng), "type": rng.choice(["accession", "sha256", "old number", "x"])}
            for _ in range(rng.randint(1, 12))
        ],
        "techniques": _slugs(rng, "techniques", 2),
        "materials": _slugs(rng, "materials", 3),
        "patterns": _slugs(rng, "patterns", 3),
        "motifs": _slugs(rng, "motifs", 3),
        "installation_locations": rng.sample(PLACES, rng.randint(0, 3)),
        "scans": [
            {
                "scan": f"scan {n}/{seed}",
                **(
                    {"device": rng.choice(["Breuckmann smartSCAN", "Artec Eva"])} if maybe() else {}
                ),
                **({"date": _partial_date(rng, 2015)} if maybe() else {}),
            }
            for n in range(rng.randint(0, 3))
        ],
    }
    optional = {
        "description": lambda: _text(rng, lines=True),
        "historical_marks": lambda: _text(rng, lines=True),
        "maker": lambda: {"name": rng.choice(PEOPLE), "kind": rng.choice(["group", "person"])},
        "production_date": lambda: rng.choice(
            [
                {"begin": _partial_date(rng, year)},
                {"end": _partial_date(rng, year)},
                {"begin": f"{year}", "end": f"{year + rng.randint(0, 30)}"},
            ]
        ),
        "style": lambda: rng.choice(sorted(concepts_in("styles")) + ["plain"]),
        "cross_section": lambda: rng.choice(sorted(concepts_in("cross-sections"))),
        "storage_location": lambda: rng.choice(PLACES),
        "made_from": lambda: rng.choice(["mould-1", "a b/c?d#e", "42"]),
    }
    for field, make in optional.items():
        if maybe():
            record[field] = make()
    return ObjectRecord.model_validate(record)
