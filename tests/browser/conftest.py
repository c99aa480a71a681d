"""Fixtures of the browser tests: one `heritage serve` with part of the demo collection, and
one Chromium. Without Chromium the tests are skipped here and fail in CI (`.ci/run` installs
Debian's package)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tests.browser.support import Offsite, browser_page, chromium_path, launch, settle
from tests.support.serve import Serve

#: The demo's first objects: buck -> mould -> casts chains, labelled, for several pattern
#: families (the neighbours a new scan's suggestions come from)
DEMO_OBJECTS = 14


@dataclass
class Site:
    serve: Serve
    url: str
    secrets: dict[str, str]  # role -> API key

    def headers(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.secrets[role]}"}


@pytest.fixture(scope="session")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    from demo import load_demo

    root = tmp_path_factory.mktemp("browser-site")
    serve = Serve(
        root / "data",
        root / "serve.log",
        # fewer viewpoints than the default 300: the pages, not the analysis, are under test
        HERITAGE_ANALYSIS_VIEWPOINTS="60",
    )
    try:
        secrets = {role: serve.secret(role) for role in ("curator", "fabricator", "researcher")}
        load_demo(serve.url, secrets["curator"], limit=DEMO_OBJECTS, progress=False)
        site = Site(serve, serve.url, secrets)
        settle(serve.url, site.headers("curator"))
        yield site
    finally:
        serve.stop()


@pytest.fixture(scope="module")  # Playwright's sync API runs an event loop on this thread:
def browser() -> Iterator[Any]:  # closed with the module, before tests calling asyncio.run
    if chromium_path() is None:
        if os.environ.get("CI"):
            pytest.fail("CI needs Chromium for the browser tests (apt-get install chromium)")
        pytest.skip("no Chromium here (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch(playwright)
        yield browser
        browser.close()


@pytest.fixture
def offsite() -> Offsite:
    return Offsite()


@pytest.fixture
def page(browser: Any, offsite: Offsite) -> Iterator[Any]:
    with browser_page(browser, offsite) as page:
        yield page
    assert not offsite.urls, f"the page tried to load from other sites: {offsite.urls}"


@pytest.fixture
def artefacts(tmp_path: Path) -> Path:
    return tmp_path
