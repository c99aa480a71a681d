"""Screenshots of every page, from the demo collection, for docs/images/ui/.

Starts a `heritage serve` of its own in a temporary directory, loads the demo collection
(`heritage demo`), waits for the workers, then visits each page in Chromium as the person who
uses it and saves what it shows.

    python scripts/ui_screenshots.py [--objects 60] [--out docs/images/ui]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from demo import load_demo  # noqa: E402
from tests.browser.support import launch, settle, sign_in  # noqa: E402
from tests.support.serve import Serve  # noqa: E402

SPARQL_EXAMPLE = 0  # the first example query, run in the editor


def a_new_scan(folder: Path) -> Path:
    """A moulding not in the demo, to upload on the upload page."""
    from synthetic import MouldingSpec, generate_moulding
    from workers.geometry.mesh_write import encode_ply

    mesh = generate_moulding(MouldingSpec(pattern="guilloche", seed=77, target_vertices=20_000))
    path = folder / "guilloche-frieze.ply"
    path.write_bytes(encode_ply(mesh.vertices, mesh.faces))
    return path


def shoot(page, out: Path, name: str, *, full: bool = True) -> None:  # type: ignore[no-untyped-def]
    if full:  # lazy images load when scrolled to, as a visitor would
        page.evaluate("() => window.scrollTo(0, document.body.scrollHeight)")
        page.wait_for_load_state("networkidle")
        page.evaluate("() => window.scrollTo(0, 0)")
    path = out / f"{name}.png"
    page.screenshot(path=str(path), full_page=full)
    print(f"  {path.relative_to(REPO_ROOT) if path.is_relative_to(REPO_ROOT) else path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=60)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/images/ui")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        serve = Serve(Path(tmp) / "data", Path(tmp) / "serve.log")
        try:
            curator = serve.secret("curator", "demo curator")
            load_demo(serve.url, curator, limit=args.objects, progress=False)
            headers = {"Authorization": f"Bearer {curator}"}
            settle(serve.url, headers, timeout=3600)
            listed = httpx.get(f"{serve.url}/objects", params={"limit": 500})
            objects = listed.json()["items"]
            moulding = next(
                o
                for o in objects
                if o["record"]["kind"] == "moulding"
                and o["record"].get("patterns")
                and o["record"].get("scans")
            )
            scan_id = moulding["record"]["scans"][0]["scan"]
            with sync_playwright() as playwright:
                browser = launch(playwright)
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(f"{serve.url}/")
                shoot(page, args.out, "collection")
                page.goto(f"{serve.url}/?pattern=egg-and-dart&kind=moulding")
                shoot(page, args.out, "collection-filtered")
                page.goto(f"{serve.url}/view/objects/{moulding['id']}")
                shoot(page, args.out, "object")
                page.goto(f"{serve.url}/view/scans/{scan_id}")
                page.wait_for_function(
                    "document.getElementById('viewer').dataset.state === 'ready'"
                )
                page.locator("#similar .card").first.wait_for()
                shoot(page, args.out, "scan")
                page.get_by_label("Saliency overlay (warm = salient)").check()
                page.wait_for_timeout(500)
                page.locator("#viewer").screenshot(path=str(args.out / "scan-saliency.png"))
                page.goto(f"{serve.url}/sparql")
                page.locator("[data-example]").nth(SPARQL_EXAMPLE).click()
                page.evaluate("() => window.heritageYasgui.getTab().query()")
                page.locator(".yasr table").wait_for()
                shoot(page, args.out, "sparql")
                page.goto(f"{serve.url}/docs")
                page.locator(".swagger-ui .opblock").first.wait_for()
                shoot(page, args.out, "api-docs", full=False)
                sign_in(page, serve.url, curator)
                page.goto(f"{serve.url}/suggestions")
                shoot(page, args.out, "suggestions")
                page.goto(f"{serve.url}/upload")
                page.set_input_files("#files", str(a_new_scan(Path(tmp))))
                page.locator("#uploads li a", has_text="open the scan").wait_for(timeout=300_000)
                shoot(page, args.out, "upload")
                page.goto(f"{serve.url}/view/scans/{scan_id}/fabricate")
                # a motif cut from the scan first: an order from a motif with a period gets
                # the comparison of direct printing with casting in moulds
                with page.expect_navigation(timeout=300_000):
                    page.get_by_role("button", name="Cut a motif from the scan").click()
                page.get_by_label("Product").select_option("motif")
                page.get_by_label("Moulding to replace (mm)").fill("1200")
                page.get_by_role("button", name="Order", exact=True).click()
                page.locator("#result img").first.wait_for(timeout=300_000)
                shoot(page, args.out, "fabricate")
                page.goto(f"{serve.url}/sign-in")
                shoot(page, args.out, "sign-in", full=False)
                browser.close()
        finally:
            serve.stop()


if __name__ == "__main__":
    main()
