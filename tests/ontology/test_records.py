"""The curator's JSON: pydantic checks syntax, and keeps sets in one canonical order."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pytest
from pydantic import ValidationError

from ontology.records import DateRange, ObjectRecord, earliest_day, latest_day
from tests.ontology.factories import FULL, MINIMAL


def errors_of(data: Mapping[str, Any]) -> str:
    with pytest.raises(ValidationError) as caught:
        ObjectRecord.model_validate(data)
    return str(caught.value)


def test_full_and_minimal_records_parse() -> None:
    record = ObjectRecord.model_validate(FULL)
    assert record.accession_id == "GJS-C-001"
    assert ObjectRecord.model_validate(MINIMAL).identifiers[0].type == "accession"


def test_missing_kind_is_reported_by_name() -> None:
    data = {key: value for key, value in MINIMAL.items() if key != "kind"}
    assert "kind\n  Field required" in errors_of(data)


def test_a_slug_must_look_like_one() -> None:
    assert "'Egg and dart' is not a vocabulary slug" in errors_of(
        MINIMAL | {"patterns": ["Egg and dart"]}
    )


def test_misspelt_fields_are_refused() -> None:
    assert "Extra inputs are not permitted" in errors_of(MINIMAL | {"colour": "white"})
    assert "Extra inputs are not permitted" in errors_of(
        MINIMAL | {"maker": {"name": "X", "role": "carver"}}
    )


def test_identifiers_are_required_and_not_blank() -> None:
    assert "at least 1 item" in errors_of(MINIMAL | {"identifiers": []})
    assert "at least 1 character" in errors_of(MINIMAL | {"identifiers": [{"value": "  "}]})


@pytest.mark.parametrize("bad", ["1820-13", "1820-02-30", "20", "1820/05", "0000", "c. 1820"])
def test_dates_are_calendar_dates(bad: str) -> None:
    assert "date" in errors_of(MINIMAL | {"production_date": {"begin": bad}})


def test_date_range_order_and_emptiness() -> None:
    assert "begins (1821) after it ends (1820)" in errors_of(
        MINIMAL | {"production_date": {"begin": "1821", "end": "1820"}}
    )
    assert "needs a begin, an end or both" in errors_of(MINIMAL | {"production_date": {}})
    # A month within the year it ends in is not "after" it.
    assert DateRange(begin="1820-06", end="1820").begin == "1820-06"


def test_partial_dates_cover_their_whole_period() -> None:
    assert str(earliest_day("1820")) == "1820-01-01"
    assert str(latest_day("1820")) == "1820-12-31"
    assert str(latest_day("1820-02")) == "1820-02-29"
    assert str(latest_day("1820-12")) == "1820-12-31"


def test_sets_are_sorted_and_deduplicated() -> None:
    record = ObjectRecord.model_validate(
        MINIMAL
        | {
            "materials": ["softwood", "hardwood", "softwood"],
            "installation_locations": ["B", "A"],
            "scans": [{"scan": "s2"}, {"scan": "s1"}],
        }
    )
    assert record.materials == ["hardwood", "softwood"]
    assert record.installation_locations == ["A", "B"]
    assert [link.scan for link in record.scans] == ["s1", "s2"]


def test_a_scan_is_linked_once() -> None:
    assert "scan 's1' is listed twice" in errors_of(
        MINIMAL | {"scans": [{"scan": "s1"}, {"scan": "s1", "device": "X"}]}
    )


def test_a_dumped_record_parses_back_equal() -> None:
    record = ObjectRecord.model_validate(FULL)
    dumped = record.model_dump(mode="json", exclude_defaults=True)
    assert ObjectRecord.model_validate(dumped) == record
