"""A real browser on a real `heritage serve`: Debian's Chromium driven by Playwright, every
request that would leave the machine refused and recorded, and axe-core for accessibility."""

from __future__ import annotations

import io
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import numpy as np
from PIL import Image

AXE = Path(__file__).parent / "vendor" / "axe-core" / "axe.min.js"
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
#: axe's impacts that fail a page (moderate and minor ones are reported, not failed)
FAILING_IMPACTS = ("serious", "critical")


def chromium_path() -> str | None:
    for candidate in (os.environ.get("HERITAGE_CHROMIUM"), *CHROMIUM_CANDIDATES):
        if candidate and Path(candidate).is_file():
            return candidate
    return shutil.which("chromium")


@dataclass
class Offsite:
    """Requests a page tried to make to another host (refused before they left)."""

    urls: list[str] = field(default_factory=list)


def guard_offsite(context: Any, offsite: Offsite) -> None:
    def route(route: Any) -> None:
        host = urlsplit(route.request.url).hostname
        if host in ("127.0.0.1", "localhost", None) or route.request.url.startswith("data:"):
            route.continue_()
        else:
            offsite.urls.append(route.request.url)
            route.abort()

    context.route("**/*", route)


def launch(playwright: Any) -> Any:
    return playwright.chromium.launch(
        executable_path=chromium_path(),
        # WebGL without a GPU: SwiftShader, Chromium's software rasteriser
        args=["--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-sandbox"],
    )


def axe_violations(page: Any) -> list[dict[str, Any]]:
    """axe-core's serious and critical violations on the page as it is now."""
    page.add_script_tag(path=str(AXE))
    result = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
    return [
        {"id": v["id"], "impact": v["impact"], "help": v["help"],
         "nodes": [n["target"] for n in v["nodes"]][:5]}
        for v in result["violations"]
        if v["impact"] in FAILING_IMPACTS
    ]  # fmt: skip


def sign_in(page: Any, base_url: str, secret: str) -> None:
    page.goto(f"{base_url}/sign-in")
    page.get_by_label("API key").fill(secret)
    page.get_by_role("button", name="Sign in").click()
    page.wait_for_url(f"{base_url}/")


def drawn_fraction(png: bytes, background: tuple[int, int, int] = (244, 241, 234)) -> float:
    """The fraction of a screenshot's pixels that are not the viewer's background."""
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    differs = np.abs(pixels - np.asarray(background, dtype=np.int16)).max(axis=2) > 12
    return float(differs.mean())


def settle(base_url: str, headers: dict[str, str], timeout: float = 600.0) -> None:
    """Wait until no job is queued or running."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        busy = 0
        for status in ("queued", "running"):
            page = httpx.get(
                f"{base_url}/jobs", params={"status": status, "limit": 1}, headers=headers
            ).json()
            busy += page["total"]
        if busy == 0:
            return
        time.sleep(1.0)
    raise TimeoutError("jobs still running")


@contextmanager
def browser_page(browser: Any, offsite: Offsite) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1280, "height": 900}, accept_downloads=True)
    guard_offsite(context, offsite)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        yield page
    finally:
        context.close()
    assert not errors, f"script errors on the page: {errors}"


def assert_accessible(page: Any) -> None:
    violations = axe_violations(page)
    assert not violations, f"axe on {page.url}: {violations}"
