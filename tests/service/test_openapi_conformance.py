"""schemathesis over the OpenAPI document (issue 19), on a small budget: every operation is
called with generated requests, anonymously and with an admin key, and must answer with no
server error, a documented status code and content type, and a body its schema describes.

The budget here is three examples an operation. `st run http://…/openapi.json --max-examples
20` against `heritage serve` gave 3,213 cases with an admin key and 3,219 without, all
passing (docs/api.md).
"""

from __future__ import annotations

from collections.abc import Callable

import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]
EXAMPLES = 3


def test_every_operation_answers_as_documented(
    client: TestClient, auth: Callable[[str], dict[str, str]]
) -> None:
    schema = schemathesis.openapi.from_dict(client.get("/openapi.json").json())
    # the app of the client fixture: its lifespan (database, store, broker) is running
    schema.app = client.app
    admin = auth("admin")
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 50
    calls: list[str] = []

    for operation in operations:

        @given(case=operation.as_strategy())
        @settings(
            max_examples=EXAMPLES, deadline=None, database=None,
            suppress_health_check=list(HealthCheck),
        )  # fmt: skip
        def answers_as_documented(case) -> None:  # type: ignore[no-untyped-def]
            case.call_and_validate(checks=CHECKS)
            case.call_and_validate(headers=admin, checks=CHECKS)
            calls.append(case.operation.label)

        answers_as_documented()
    assert set(calls) == {operation.label for operation in operations}  # each was called
