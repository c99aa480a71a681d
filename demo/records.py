"""The demo collection as data: George Jackson and Sons' Regency ornament.

:func:`demo_catalogue` gives bucks, the moulds taken from them, the mouldings cast in those,
running moulds and the cornices run with them, and store finds of unknown origin, each with
the spec of its synthetic scan. Deterministic: the same catalogue gives the same bytes.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from synthetic import PATTERN_MOTIFS, PATTERNS, MouldingSpec, ProfileElement

__all__ = ["DemoItem", "demo_catalogue"]

Kind = Literal["moulding", "buck", "mould", "running-mould"]

#: The demo's rights, as a museum would state them: the objects are out of copyright
#: (Public Domain Mark), the scans the museum made are CC BY 4.0 with its credit line.
OBJECT_RIGHTS = {
    "licence": "https://creativecommons.org/publicdomain/mark/1.0/",
    "credit_line": "The Regency Town House, Brighton and Hove",
}
SCAN_RIGHTS = {
    "licence": "https://creativecommons.org/licenses/by/4.0/",
    "rights_holder": "The Regency Town House",
    "credit_line": "3D scan: The Regency Town House, CC BY 4.0",
}
MAKER = {"name": "George Jackson and Sons", "kind": "group"}
STYLE = "regency"

# What a pattern is called in a title, the member it is worked on, where it is used.
_PATTERN_NAMES: dict[str, tuple[str, str, str]] = {
    "egg-and-dart": ("Egg and dart", "ovolo", "cornice, ovolo bed mould"),
    "bead-and-reel": ("Bead and reel", "astragal", "astragal, picture rail"),
    "dentil": ("Dentil", "fillet", "cornice, dentil course"),
    "fret": ("Greek fret", "fillet", "frieze band"),
    "leaf": ("Acanthus leaf", "cyma-reversa", "cyma, cornice crown"),
    "anthemion-palmette": ("Anthemion and palmette", "fillet", "frieze"),
    "rope": ("Rope", "torus", "torus, door architrave"),
    "guilloche": ("Guilloche", "fillet", "band with rosettes, ceiling rib"),
    "plain": ("Plain", "cyma-recta", "cornice, cyma recta crown"),
}
# How an object with no pattern recorded is titled (the accession is appended).
_UNLABELLED_TITLES = (
    "Cornice fragment",
    "Moulding, pattern not recorded",
    "Frieze section from the store",
    "Length of moulding",
    "Ornament fragment, uncatalogued",
)
_ROOMS = (
    "drawing room",
    "dining room",
    "entrance hall",
    "morning room",
    "library",
    "staircase hall",
    "first-floor saloon",
)
_ADDRESSES = (
    "13 Brunswick Square, Hove",
    "Royal Pavilion, Brighton",
    "21 Sussex Square, Kemp Town, Brighton",
    "32 Adelaide Crescent, Hove",
    "9 Regency Square, Brighton",
    "4 Royal Crescent, Brighton",
    "14 Lewes Crescent, Kemp Town, Brighton",
    "Marine Parade, Brighton",
    "Brunswick Terrace, Hove",
    "Oriental Place, Brighton",
    "Montpelier Crescent, Brighton",
    "Bedford Square, Brighton",
)
_MARKS = (
    "stamped 'G. JACKSON & SONS, RATHBONE PLACE'",
    "pencilled 'No. 7' on the back",
    "incised batch number 'J 214'",
    "chalked 'drawing room, N wall'",
    "paper label 'Jackson pattern book, pl. 32'",
    "scratched 'W.H. 1826'",
)
_DEVICES = ("Artec Space Spider", "Artec Eva", "Creaform Go!SCAN 50", "Einscan Pro HD")
_SCAN_DATES = ("2025-09", "2025-11", "2026-01", "2026-02", "2026")
_PERIODS = (25.0, 32.0, 38.0, 45.0, 50.0, 56.0, 64.0, 72.0, 80.0, 90.0)
_SCALES = (1.0, 0.8, 1.2, 0.9, 1.5, 1.1)
_REPEATS = (4.0, 3.5, 5.0, 2.5, 6.0, 4.5, 3.0)
_PHASES = (0.0, 0.25, 0.0, 0.5, 0.1, 0.0, 0.75)
_VERTICES = (20_000, 30_000, 40_000, 25_000, 50_000, 35_000, 60_000)

# Profiles a running mould is cut to (plain work only: no band).
_RUN_PROFILES: dict[str, tuple[tuple[ProfileElement, ...], str, str]] = {
    "ogee": (
        (
            ProfileElement("fillet", 6, 4),
            ProfileElement("cyma-reversa", 28, 18),
            ProfileElement("fillet", 4, 2),
            ProfileElement("cavetto", 20, 14),
            ProfileElement("fillet", 5, 3),
        ),
        "cyma-reversa",
        "ogee cornice",
    ),
    "bead": (
        (
            ProfileElement("fillet", 5, 3),
            ProfileElement("torus", 20, 10),
            ProfileElement("fillet", 4, 0),
            ProfileElement("cavetto", 18, 12),
            ProfileElement("fillet", 5, 3),
        ),
        "torus",
        "torus and cove cornice",
    ),
    "cove": (
        (
            ProfileElement("fillet", 6, 4),
            ProfileElement("cavetto", 36, 28),
            ProfileElement("fillet", 6, 3),
        ),
        "cavetto",
        "coved cornice",
    ),
    "cyma": (
        (
            ProfileElement("fillet", 8, 6),
            ProfileElement("cavetto", 22, 16),
            ProfileElement("fillet", 6, 4),
            ProfileElement("cyma-recta", 30, 22),
            ProfileElement("fillet", 5, 3),
        ),
        "cyma-recta",
        "cyma recta cornice",
    ),
}


@dataclass(frozen=True)
class DemoItem:
    """One object of the demo collection and how its scan is generated.

    ``record`` is the object's JSON (:class:`ontology.records.ObjectRecord`) without
    ``made_from`` and ``scans``, which name ids the service gives out; ``made_from`` is the
    accession of the buck or mould it was produced from, an earlier item of the catalogue.
    """

    accession: str
    spec: MouldingSpec
    record: Mapping[str, Any] = field(hash=False)
    made_from: str | None = None
    device: str = _DEVICES[0]
    scan_date: str = "2026"

    @property
    def kind(self) -> str:
        return str(self.record["kind"])

    @property
    def labelled(self) -> bool:
        """Whether the record carries curated patterns, motifs and style."""
        return bool(self.record.get("patterns"))

    @property
    def filename(self) -> str:
        return f"{self.accession.lower()}.ply"

    def object_record(self, *, scan_id: str, made_from_id: str | None) -> dict[str, Any]:
        """The JSON to ``POST /objects``, with the scan and the source object's id filled in."""
        record = copy.deepcopy(dict(self.record))
        if made_from_id is not None:
            record["made_from"] = made_from_id
        record["scans"] = [{"scan": scan_id, "device": self.device, "date": self.scan_date}]
        return record


class _Builder:
    """Accumulates items, numbering accessions and cycling the variation tables."""

    def __init__(self) -> None:
        self.items: list[DemoItem] = []

    @property
    def n(self) -> int:
        return len(self.items)

    def pick(self, table: tuple[Any, ...], stride: int = 1) -> Any:
        return table[(self.n * stride) % len(table)]

    def labelled(self) -> bool:
        return self.n % 3 != 2  # two in three carry curated labels

    def add(
        self,
        *,
        kind: Kind,
        pattern: str,
        title: str,
        unlabelled_title: str,
        materials: list[str],
        techniques: list[str],
        begin: int,
        end: int,
        period_mm: float,
        made_from: str | None = None,
        description: str | None = None,
        installed: bool = False,
        cross_section: str | None = None,
        **spec: Any,
    ) -> str:
        accession = f"JACK-{self.n + 1:04d}"
        labelled = self.labelled()
        bay, shelf = 1 + self.n % 6, "ABCD"[self.n % 4]
        record: dict[str, Any] = {
            "kind": kind,
            "title": title if labelled else f"{unlabelled_title} ({accession})",
            "identifiers": [{"value": accession, "type": "accession"}],
            "maker": dict(MAKER),
            "production_date": {"begin": str(begin), "end": str(end)},
            "materials": materials,
            "storage_location": f"Regency Town House store, bay {bay}, shelf {shelf}",
            # where the object lies is for the museum's staff; the record is public, and the
            # object, made two centuries ago, is out of copyright
            "field_visibility": {"storage_location": "restricted"},
            "rights": dict(OBJECT_RIGHTS),
        }
        if techniques:
            record["techniques"] = techniques
        if description:
            record["description"] = description
        if self.n % 4 == 1:
            record["historical_marks"] = self.pick(_MARKS, 5)
        if installed:
            record["installation_locations"] = [self.pick(_ADDRESSES, 7)]
        if labelled:
            record["style"] = STYLE
            record["patterns"] = [pattern]
            motifs = list(PATTERN_MOTIFS[pattern])
            if motifs:
                record["motifs"] = motifs
            record["cross_section"] = cross_section or _PATTERN_NAMES[pattern][1]
        defaults: dict[str, Any] = {
            "scale": self.pick(_SCALES),
            "repeats": self.pick(_REPEATS, 3),
            "phase": self.pick(_PHASES, 2),
            "target_vertices": self.pick(_VERTICES),
        }
        self.items.append(
            DemoItem(
                accession=accession,
                spec=MouldingSpec(
                    kind=kind,
                    pattern=pattern,
                    period_mm=period_mm,
                    style=STYLE,
                    seed=1000 + self.n,
                    **(defaults | spec),
                ),
                record=record,
                made_from=made_from,
                device=self.pick(_DEVICES, 3),
                scan_date=self.pick(_SCAN_DATES),
            )
        )
        return accession


def _chains(b: _Builder) -> None:
    """Buck -> mould -> one or two casts, one chain per pattern family."""
    casts_per_chain = {"egg-and-dart": 2, "bead-and-reel": 2, "fret": 2}
    casts_per_chain |= {"anthemion-palmette": 2, "guilloche": 2}
    for i, pattern in enumerate(PATTERNS):
        name, _, use = _PATTERN_NAMES[pattern]
        lower = name.lower()
        period = _PERIODS[(3 * i + 4) % len(_PERIODS)]
        scale = _SCALES[i % len(_SCALES)]  # one size for the whole chain: a cast is its mould's
        year = 1782 + 5 * i  # 1782 .. 1822
        wood = "hardwood" if i % 2 == 0 else "softwood"
        buck = b.add(
            kind="buck",
            pattern=pattern,
            title=f"Buck for the {lower} {use}",
            unlabelled_title="Carved buck",
            materials=[wood],
            techniques=["carving"],
            begin=year,
            end=year + 2,
            period_mm=period,
            description=f"Carved {'mahogany' if wood == 'hardwood' else 'pine'} master, "
            "from which the workshop took its plaster moulds.",
            scale=scale,
            repeats=3.0,
            phase=0.0,
        )
        mould = b.add(
            kind="mould",
            pattern=pattern,
            title=f"Mould for the {lower} {use}",
            unlabelled_title="Plaster piece mould",
            materials=["plaster"],
            techniques=["casting"],
            begin=year + 2,
            end=year + 3,
            period_mm=period,
            made_from=buck,
            description="Plaster piece mould taken from the carved buck.",
            scale=scale,
            repeats=3.0,
            phase=0.0,
        )
        for j in range(casts_per_chain.get(pattern, 1)):
            material = "composition-plaster" if (i + j) % 3 == 0 else "plaster"
            painted = (i + j) % 2 == 1
            room = _ROOMS[(i + 2 * j) % len(_ROOMS)]
            b.add(
                kind="moulding",
                pattern=pattern,
                title=f"{name} {use}, {room}",
                unlabelled_title=_UNLABELLED_TITLES[(i + j) % len(_UNLABELLED_TITLES)],
                materials=[material],
                techniques=["casting"],
                begin=year + 3 + 2 * j,
                end=year + 8 + 2 * j,
                period_mm=period,
                scale=scale,
                made_from=mould,
                installed=True,
                description=f"Cast from the mould in {material.replace('-', ' ')}"
                + (", under later paint." if painted else "."),
                colour=painted,
                paint_layers=1 + (i + j) % 3 if painted else 0,
                noise_mm=0.05 * (j + 1),
                ragged_ends=j == 1,
            )


def _running(b: _Builder) -> None:
    """Running moulds and the plain cornices run in situ with them (no cast, no buck)."""
    run_profiles = ("ogee", "bead", "cove")
    for i, name in enumerate(run_profiles):
        profile, member, use = _RUN_PROFILES[name]
        year = 1798 + 9 * i
        b.add(
            kind="running-mould",
            pattern="plain",
            title=f"Running mould for {'an' if use[0] in 'aeiou' else 'a'} {use}",
            unlabelled_title="Running mould",
            materials=["softwood"],
            techniques=[],
            begin=year,
            end=year + 1,
            period_mm=_PERIODS[(2 * i + 5) % len(_PERIODS)],
            description="Zinc profile plate nailed to a pine stock and slipper.",
            cross_section=member,
            profile=profile,
            repeats=1.0,
            phase=0.0,
        )
    for i, name in enumerate(("ogee", "bead", "cove", "cyma", "ogee", "cyma", "bead")):
        profile, member, use = _RUN_PROFILES[name]
        year = 1800 + 5 * i
        b.add(
            kind="moulding",
            pattern="plain",
            title=f"Run {use}, {_ROOMS[i % len(_ROOMS)]}",
            unlabelled_title="Length of run cornice",
            materials=["plaster"],
            techniques=["running"],
            begin=year,
            end=year + 2,
            period_mm=_PERIODS[(i + 3) % len(_PERIODS)],
            installed=True,
            description="Run in situ in lime plaster with a running mould; taken down "
            "in the 1970s.",
            cross_section=member,
            profile=profile,
            noise_mm=0.1 if i % 2 else 0.0,
            random_pose=i % 3 == 0,
            colour=i % 2 == 1,
            paint_layers=(i % 3) + 1 if i % 2 == 1 else 0,
        )


def _store_finds(b: _Builder) -> None:
    """Single mouldings with no chain in the collection, in every state of repair."""
    for i in range(18):
        pattern = PATTERNS[(2 * i + 1) % len(PATTERNS)]
        name, _, use = _PATTERN_NAMES[pattern]
        carved = i % 7 == 3
        painted = i % 3 == 0
        year = 1785 + (7 * i) % 50  # 1785 .. 1834
        b.add(
            kind="moulding",
            pattern=pattern,
            title=f"{name} {use}, {_ROOMS[(i + 3) % len(_ROOMS)]}",
            unlabelled_title=_UNLABELLED_TITLES[i % len(_UNLABELLED_TITLES)],
            materials=["hardwood"] if carved else [("plaster", "composition-plaster")[i % 2]],
            techniques=["carving"] if carved else ["casting"],
            begin=year,
            end=year + 5,
            period_mm=_PERIODS[(7 * i + 2) % len(_PERIODS)],
            installed=i % 2 == 0,
            description=(
                "Salvaged length, broken at both ends." if i % 4 == 1 else "Salvaged length."
            ),
            noise_mm=(0.0, 0.1, 0.2, 0.3)[i % 4],
            holes=(0, 1, 0, 3, 2)[i % 5],
            ragged_ends=i % 4 == 1,
            random_pose=i % 3 == 1,
            colour=painted or i % 5 == 2,
            paint_layers=1 + i % 3 if painted else 0,
        )


def demo_catalogue() -> list[DemoItem]:
    """The demo collection, in load order (a buck before its mould before its casts).

    Returns
    -------
    list of DemoItem
        Sixty objects, accessions ``JACK-0001`` to ``JACK-0060``: one buck -> mould ->
        cast(s) chain per pattern family, three running moulds and seven cornices run with
        them, and eighteen store finds. Two in three carry curated ``patterns``, ``motifs``
        and ``style``; the rest have none, for enrichment to propose.
    """
    b = _Builder()
    _chains(b)
    _running(b)
    _store_finds(b)
    return b.items
