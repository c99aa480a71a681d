"""Loading the demo collection into a running service over HTTP, as a curator's client would.

:func:`load_demo` generates every scan of :func:`demo.records.demo_catalogue`, uploads it and
creates the record. A second load adds nothing (identical uploads dedupe; an accession
already in the collection is found and kept).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any

import httpx
from tqdm import tqdm

from demo.records import SCAN_RIGHTS, DemoItem, demo_catalogue
from synthetic import generate_moulding

__all__ = ["CURATOR_HINT", "DemoError", "DemoSummary", "load_demo"]

CURATOR_HINT = (
    "create a curator key with `heritage keys create --role curator` and pass it with "
    "--key or set HERITAGE_API_KEY"
)


class DemoError(Exception):
    """Loading stopped; the message says why and what to do."""


@dataclass
class DemoSummary:
    objects_created: int = 0
    objects_present: int = 0
    scans_uploaded: int = 0
    scans_present: int = 0
    object_ids: dict[str, str] = field(default_factory=dict)  # accession -> object id

    def __str__(self) -> str:
        return (
            f"objects: {self.objects_created} created, {self.objects_present} already present; "
            f"scans: {self.scans_uploaded} uploaded, {self.scans_present} already present"
        )


_RETRIES = 4  # for 503: the database busy or a backing service restarting


class _Api:
    def __init__(self, base_url: str, api_key: str, timeout: float) -> None:
        self.base_url = base_url.rstrip("/")
        self.client = httpx.Client(
            base_url=self.base_url,
            headers={"Authorization": f"Bearer {api_key}"},
            timeout=httpx.Timeout(timeout, connect=5.0),
        )

    def close(self) -> None:
        self.client.close()

    def send(self, method: str, path: str, what: str, **kwargs: Any) -> httpx.Response:
        """The response, after retrying 503; DemoError if the service cannot be reached."""
        for attempt in range(_RETRIES + 1):
            try:
                response = self.client.request(method, path, **kwargs)
            except httpx.TimeoutException:
                raise DemoError(
                    f"{what}: the service at {self.base_url} did not answer in time"
                ) from None
            except httpx.TransportError as exc:
                reason = str(exc) or type(exc).__name__
                raise DemoError(
                    f"the service at {self.base_url} is not reachable ({reason}); is "
                    "`heritage serve` running there? (give its address with --url)"
                ) from None
            if response.status_code != 503 or attempt == _RETRIES:
                return response
            time.sleep(min(_retry_after(response), 5.0))
        raise AssertionError("unreachable")

    def check(self, response: httpx.Response, what: str) -> dict[str, Any]:
        """The JSON body of a success; DemoError naming the problem otherwise."""
        if response.is_success:
            body = response.json()
            assert isinstance(body, dict)
            return body
        detail = _detail(response)
        if response.status_code == 401:
            raise DemoError(
                f"{what}: the service refused the API key (401 {detail}). Loading the demo "
                f"needs a curator key: {CURATOR_HINT}"
            )
        if response.status_code == 403:
            raise DemoError(
                f"{what}: the key may not write the collection (403 {detail}). Loading the "
                f"demo needs a curator key: {CURATOR_HINT}"
            )
        raise DemoError(f"{what}: HTTP {response.status_code}: {detail}")

    def check_health(self) -> None:
        """DemoError unless a heritage service answers and says it can take writes."""
        response = self.send("GET", "/health", "checking the service")
        if response.status_code == 503:
            try:
                checks = response.json().get("checks", {})
            except ValueError:
                checks = {}
            failing = ", ".join(f"{k}: {v}" for k, v in checks.items() if v != "ok")
            raise DemoError(
                f"the service at {self.base_url} is unavailable ({failing or _detail(response)})"
            )
        if not response.is_success:
            raise DemoError(
                f"{self.base_url} does not look like the heritage service "
                f"(GET /health answered {response.status_code}); check --url"
            )

    def find(self, accession: str) -> dict[str, Any] | None:
        what = f"looking up {accession}"
        response = self.send("GET", "/objects", what, params={"accession": accession, "limit": 1})
        items = self.check(response, what)["items"]
        return items[0] if items else None


def _retry_after(response: httpx.Response) -> float:
    try:
        return max(float(response.headers.get("Retry-After", "1")), 0.5)
    except ValueError:
        return 1.0


def _detail(response: httpx.Response) -> str:
    """The problem+json ``detail`` (or the body) of an error response."""
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:300] or response.reason_phrase
    if isinstance(body, dict):
        return str(body.get("detail") or body.get("title") or body)
    return str(body)[:300]


def load_demo(
    base_url: str,
    api_key: str,
    *,
    limit: int | None = None,
    progress: bool = True,
    timeout: float = 120.0,
) -> DemoSummary:
    """Generate, upload and describe the demo collection in a running service.

    Parameters
    ----------
    base_url : str
        The service, e.g. ``http://127.0.0.1:8000``.
    api_key : str
        A curator key (``heritage keys create --role curator``).
    limit : int, optional
        Load only the first ``limit`` items of :func:`demo_catalogue` (a prefix, so every
        ``made_from`` still points at a loaded object).
    progress : bool
        Show a progress bar on stderr.
    timeout : float
        Seconds to wait for one response.

    Returns
    -------
    DemoSummary
        What was created and what was already there.

    Raises
    ------
    DemoError
        The service is not reachable, refuses the key, or rejects a scan or a record.
    """
    items = demo_catalogue()[:limit] if limit is not None else demo_catalogue()
    summary = DemoSummary()
    api = _Api(base_url, api_key, timeout)
    try:
        api.check_health()
        with tqdm(items, unit="object", desc="demo", file=sys.stderr, disable=not progress) as bar:
            for item in bar:
                bar.set_postfix_str(item.accession, refresh=False)
                _load_one(api, item, summary)
    finally:
        api.close()
    return summary


def _load_one(api: _Api, item: DemoItem, summary: DemoSummary) -> None:
    existing = api.find(item.accession)
    if existing is not None:
        summary.object_ids[item.accession] = existing["id"]
        summary.objects_present += 1
        summary.scans_present += len(existing["record"].get("scans", []))
        return
    made_from_id = None
    if item.made_from is not None:
        made_from_id = summary.object_ids.get(item.made_from)
        if made_from_id is None:
            source = api.find(item.made_from)
            if source is None:
                raise DemoError(f"{item.accession} is made from {item.made_from}, not loaded")
            made_from_id = summary.object_ids[item.made_from] = source["id"]

    ply = generate_moulding(item.spec).ply_bytes()
    what = f"uploading the scan of {item.accession}"
    response = api.send(
        "POST",
        "/scans",
        what,
        files={"file": (item.filename, ply, "application/x-ply")},
        data={"units": "mm", **SCAN_RIGHTS},
    )
    scan = api.check(response, what)
    if response.status_code == 201:
        summary.scans_uploaded += 1
    else:
        summary.scans_present += 1

    what = f"creating {item.accession}"
    record = item.object_record(scan_id=scan["id"], made_from_id=made_from_id)
    response = api.send("POST", "/objects", what, json=record)
    if response.status_code == 409:  # created meanwhile by someone else
        found = api.find(item.accession)
        if found is None:
            api.check(response, what)
        else:
            summary.object_ids[item.accession] = found["id"]
            summary.objects_present += 1
            return
    created = api.check(response, what)
    summary.object_ids[item.accession] = created["id"]
    summary.objects_created += 1
