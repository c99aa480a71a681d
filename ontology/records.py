"""The JSON a curator writes by hand to describe one collection object.

These models check syntax only: types, slugs, dates. Whether a slug names a concept of the
right scheme, or a reference points at an object that exists, is decided by the SHACL shapes
(:mod:`ontology.validation`) so the curator gets one report naming every problem.

Multi-valued fields other than ``identifiers`` are sets: they are kept sorted and without
repeats, which is also the order a graph gives them back in, so a record survives
``graph_to_record(record_to_graph(record))`` unchanged.
"""

from __future__ import annotations

import re
from datetime import date
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    model_validator,
)

__all__ = [
    "DateRange",
    "Identifier",
    "Maker",
    "ObjectRecord",
    "PartialDate",
    "Rights",
    "ScanLink",
    "Slug",
    "earliest_day",
    "latest_day",
    "withheld_for",
]

SLUG_PATTERN = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*$")
_PARTIAL_DATE = re.compile(r"^(\d{4})(?:-(\d{2})(?:-(\d{2}))?)?$")

#: The longest texts and lists a record holds (a 422 past them): a name, title or place; a
#: description or marks; an identifier (the accession index's width); any list of terms.
MAX_TEXT, MAX_LONG_TEXT, MAX_IDENTIFIER, MAX_LIST, MAX_SCANS = 500, 20_000, 200, 50, 500
# C0 controls and the bidirectional overrides, embeddings and isolates: text that would
# show other than it reads (a right-to-left override hides a name's real order)
_NEVER = "\x00-\x08\x0b\x0c\x0e-\x1f\x7f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069"
_FORBIDDEN_IN_LINE = re.compile(f"[{_NEVER}\t\n\r]")
_FORBIDDEN_IN_TEXT = re.compile(f"[{_NEVER}]")


def _plain(pattern: re.Pattern[str]) -> AfterValidator:
    def check(value: str) -> str:
        found = pattern.search(value)
        if found is not None:
            raise ValueError(
                f"holds the control or bidirectional character U+{ord(found.group()):04X} at "
                f"position {found.start()}: remove it"
            )
        return value

    return AfterValidator(check)


Text = Annotated[
    str,
    StringConstraints(strip_whitespace=True, min_length=1, max_length=MAX_TEXT),
    _plain(_FORBIDDEN_IN_LINE),
]
#: a description or marks: lines and tabs allowed
LongText = Annotated[
    str,
    StringConstraints(strip_whitespace=True, min_length=1, max_length=MAX_LONG_TEXT),
    _plain(_FORBIDDEN_IN_TEXT),
]
IdentifierText = Annotated[
    str,
    StringConstraints(strip_whitespace=True, min_length=1, max_length=MAX_IDENTIFIER),
    _plain(_FORBIDDEN_IN_LINE),
]


def _check_slug(value: str) -> str:
    if not SLUG_PATTERN.fullmatch(value):
        raise ValueError(
            f"{value!r} is not a vocabulary slug: use lower-case letters, digits and single "
            "hyphens, e.g. 'egg-and-dart'"
        )
    return value


def _date_parts(value: str) -> tuple[int, int | None, int | None]:
    match = _PARTIAL_DATE.fullmatch(value)
    if match is None:
        raise ValueError(f"{value!r} is not a date: write YYYY, YYYY-MM or YYYY-MM-DD")
    year, month, day = (int(part) if part else None for part in match.groups())
    assert year is not None  # the pattern requires it
    try:
        date(year, month or 1, day or 1)
    except ValueError as exc:
        raise ValueError(f"{value!r} is not a calendar date: {exc}") from None
    return year, month, day


def _check_partial_date(value: str) -> str:
    _date_parts(value)
    return value


Slug = Annotated[
    str, StringConstraints(strip_whitespace=True, max_length=100), AfterValidator(_check_slug)
]
PartialDate = Annotated[
    str, StringConstraints(strip_whitespace=True), AfterValidator(_check_partial_date)
]


def _sorted_unique(values: list[str]) -> list[str]:
    return sorted(set(values))


SlugSet = Annotated[list[Slug], Field(max_length=MAX_LIST), AfterValidator(_sorted_unique)]
TextSet = Annotated[list[Text], Field(max_length=MAX_LIST), AfterValidator(_sorted_unique)]


def earliest_day(value: str) -> date:
    """The first day a partial date can mean.

    Parameters
    ----------
    value : str
        ``"YYYY"``, ``"YYYY-MM"`` or ``"YYYY-MM-DD"``.

    Returns
    -------
    datetime.date
        1 January for a year, the 1st for a month, the day itself for a full date.
    """
    year, month, day = _date_parts(value)
    return date(year, month or 1, day or 1)


def latest_day(value: str) -> date:
    """The last day a partial date can mean (31 December for a year, month end for a month).

    Parameters
    ----------
    value : str
        ``"YYYY"``, ``"YYYY-MM"`` or ``"YYYY-MM-DD"``.

    Returns
    -------
    datetime.date
    """
    year, month, day = _date_parts(value)
    if day is not None:
        return date(year, month or 1, day)
    if month is None:
        return date(year, 12, 31)
    next_month = date(year + month // 12, month % 12 + 1, 1)
    return date.fromordinal(next_month.toordinal() - 1)


class _Strict(BaseModel):
    # A hand-written record with a misspelt field should fail, not lose the value.
    model_config = ConfigDict(extra="forbid")


class Identifier(_Strict):
    """An identifier the object carries; ``type`` is an identifier-types slug or free text."""

    value: IdentifierText
    type: Text = "accession"


class Maker(_Strict):
    """Who made the object: a firm or workshop (``group``) or one ``person``."""

    name: Text
    kind: Literal["group", "person"] = "group"


class DateRange(_Strict):
    """When something happened, as loosely as it is known: a begin, an end, or both."""

    begin: PartialDate | None = None
    end: PartialDate | None = None

    @model_validator(mode="after")
    def _ordered_and_not_empty(self) -> DateRange:
        if self.begin is None and self.end is None:
            raise ValueError("a date range needs a begin, an end or both")
        if self.begin and self.end and earliest_day(self.begin) > latest_day(self.end):
            raise ValueError(f"the range begins ({self.begin}) after it ends ({self.end})")
        return self


#: Licences and rights statements a record may name: rightsstatements.org's statements and
#: Creative Commons' licences and public-domain tools, by their canonical IRIs.
LICENCE_PATTERN = re.compile(
    r"^(?:http://rightsstatements\.org/vocab/[A-Za-z-]+/1\.0/"
    r"|https?://creativecommons\.org/(?:licenses/[a-z-]+/\d\.\d(?:/[a-z]{2})?"
    r"|publicdomain/(?:zero/1\.0|mark/1\.0))/)$"
)


def _check_licence(value: str) -> str:
    if not LICENCE_PATTERN.match(value):
        raise ValueError(
            f"{value!r} is not a rightsstatements.org statement or a Creative Commons licence "
            "IRI, e.g. http://rightsstatements.org/vocab/InC/1.0/ or "
            "https://creativecommons.org/licenses/by/4.0/"
        )
    return value


Licence = Annotated[str, StringConstraints(strip_whitespace=True), AfterValidator(_check_licence)]


class Rights(_Strict):
    """Under what terms something may be used: a licence or rights statement (its IRI), who
    holds the rights, and the credit line to print beside it."""

    licence: Licence
    holder: Text | None = None
    credit_line: LongText | None = None


Visibility = Literal["public", "restricted", "private"]
#: Fields a record may withhold from viewers below a level (the rest always show).
WithholdableField = Literal[
    "description",
    "historical_marks",
    "maker",
    "designer",
    "production_date",
    "storage_location",
    "installation_locations",
    "made_from",
    "scans",
    "rights",
]


class ScanLink(_Strict):
    """A scan (by scan id) that digitised this object, with the device and date if known."""

    scan: Text
    device: Text | None = None
    date: PartialDate | None = None


def _scans_by_id(links: list[ScanLink]) -> list[ScanLink]:
    seen: set[str] = set()
    for link in links:
        if link.scan in seen:
            raise ValueError(f"scan {link.scan!r} is listed twice")
        seen.add(link.scan)
    return sorted(links, key=lambda link: link.scan)


class ObjectRecord(_Strict):
    """One collection object as a curator describes it.

    ``kind``, ``techniques``, ``materials``, ``style``, ``patterns``, ``motifs`` and
    ``cross_section`` are slugs of concepts in the vocabulary (``GET /vocabulary``);
    ``made_from`` is the id of the mould or buck this object was produced from.
    """

    kind: Slug
    title: Text
    identifiers: Annotated[list[Identifier], Field(min_length=1, max_length=MAX_LIST)]
    description: LongText | None = None
    historical_marks: LongText | None = None
    maker: Maker | None = None
    designer: Maker | None = None  # who designed the form, when that is not the maker
    production_date: DateRange | None = None
    techniques: SlugSet = []
    materials: SlugSet = []
    style: Slug | None = None
    patterns: SlugSet = []
    motifs: SlugSet = []
    cross_section: Slug | None = None
    storage_location: Text | None = None
    installation_locations: TextSet = []
    made_from: Text | None = None
    scans: Annotated[list[ScanLink], Field(max_length=MAX_SCANS), AfterValidator(_scans_by_id)] = []
    rights: Rights | None = None
    #: who may see the record: anyone, any key, or curators; until ``embargo_until``, when it
    #: becomes public (an embargo without a visibility means private until then)
    visibility: Visibility = "public"
    embargo_until: date | None = None
    #: fields shown only to viewers of this level or above, e.g. a storage location
    field_visibility: dict[WithholdableField, Literal["restricted", "private"]] = {}

    @model_validator(mode="before")
    @classmethod
    def _embargo_means_private(cls, data: object) -> object:
        if isinstance(data, dict) and data.get("embargo_until") and "visibility" not in data:
            return {**data, "visibility": "private"}
        return data

    @model_validator(mode="after")
    def _embargo_needs_a_closed_record(self) -> ObjectRecord:
        if self.embargo_until is not None and self.visibility == "public":
            raise ValueError("an embargo needs visibility 'restricted' or 'private' until then")
        return self

    @property
    def accession_id(self) -> str | None:
        """The value of the first identifier of type ``accession``, if there is one."""
        return next((i.value for i in self.identifiers if i.type == "accession"), None)


_FIELD_LEVEL = {"restricted": 1, "private": 2}


def withheld_from(data: dict[str, object], level: int) -> dict[str, object]:
    """`withheld_for` on a record's JSON (as stored), before it is validated: a page of
    records is projected without copying models."""
    shown = data.get("field_visibility")
    if level >= max(_FIELD_LEVEL.values()) or not shown or not isinstance(shown, dict):
        return data
    hidden = {f for f, needs in shown.items() if _FIELD_LEVEL.get(str(needs), 2) > level}
    return {k: v for k, v in data.items() if k not in hidden and k != "field_visibility"}


def withheld_for(record: ObjectRecord, level: int) -> ObjectRecord:
    """The record as a viewer of ``level`` (0 anyone, 1 any key, 2 curators) sees it: the
    fields it withholds from that level left out, and which fields it withholds with them."""
    if level >= max(_FIELD_LEVEL.values()) or not record.field_visibility:
        return record
    hidden = {f for f, needs in record.field_visibility.items() if _FIELD_LEVEL[needs] > level}
    empty: dict[str, object] = {
        f: ObjectRecord.model_fields[f].get_default(call_default_factory=True) for f in hidden
    }
    return record.model_copy(update={**empty, "field_visibility": {}})
