"""The pages in a real browser against a real `heritage serve` (workers, store, the demo's
first chains): each journey a person takes, every page checked with axe-core, and nothing
loaded from another site (the `page` fixture fails the test if anything tries)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import httpx
import pytest
import trimesh

from demo import demo_catalogue
from synthetic import generate_moulding
from tests.browser.conftest import Site
from tests.browser.support import (
    assert_accessible,
    axe_violations,
    drawn_fraction,
    settle,
    sign_in,
)
from workers.geometry.mesh_write import encode_ply

pytestmark = pytest.mark.slow


def _count(text: str) -> int:
    found = re.search(r"([\d,]+) object", text)
    assert found is not None, text
    return int(found.group(1).replace(",", ""))


def test_a_visitor_filters_the_collection_by_keyboard_and_opens_a_record(site: Site, page) -> None:  # type: ignore[no-untyped-def]
    page.goto(f"{site.url}/")
    assert_accessible(page)
    everything = _count(page.locator("#found").inner_text())
    assert everything >= 10
    assert page.locator(".card img").count() > 0, "the analysed objects show their thumbnails"
    for alt in page.locator(".card img").evaluate_all("els => els.map(e => e.alt)"):
        assert alt.strip()
    # keyboard only: the first pattern's checkbox, ticked with the space bar, applies at once
    box = page.locator('.facet input[name="pattern"]').first
    value = box.get_attribute("value")
    box.focus()
    with page.expect_navigation():
        page.keyboard.press("Space")
    assert f"pattern={value}" in page.url
    filtered = _count(page.locator("#found").inner_text())
    assert 0 < filtered < everything
    assert page.locator('.facet input[name="pattern"]:checked').count() == 1
    # a card leads to its record, whose production chain links onwards
    page.locator(".card a").first.click()
    page.wait_for_url(re.compile(r"/view/objects/"))
    assert page.locator("h1").inner_text()
    assert_accessible(page)
    assert page.locator("ol.chain a").count() >= 1
    for path in ("/sign-in", "/licences", "/view/objects/nope"):  # the form, a list, an error
        page.goto(f"{site.url}{path}")
        assert_accessible(page)
    # Swagger UI puts a copy button inside each operation's toggle: its markup, not ours, and
    # the one serious violation allowed (its colours and the page's language are mended)
    page.goto(f"{site.url}/docs")
    page.locator(".swagger-ui .opblock").first.wait_for()
    assert {v["id"] for v in axe_violations(page)} <= {"nested-interactive"}


def _new_scan_file(tmp: Path) -> Path:
    """A moulding of the demo's first pattern family, not in the collection (another seed)."""
    spec = dataclasses.replace(demo_catalogue()[3].spec, seed=9_001, target_vertices=20_000)
    mesh = generate_moulding(spec)
    path = tmp / "unlabelled-cornice.ply"
    path.write_bytes(encode_ply(mesh.vertices, mesh.faces))
    return path


def test_the_curators_journey_from_upload_to_a_printed_motif(  # type: ignore[no-untyped-def]
    site: Site, page, tmp_path: Path
) -> None:
    curator = site.headers("curator")
    made = httpx.post(
        f"{site.url}/objects",
        headers=curator,
        json={
            "kind": "moulding",
            "title": "Unlabelled cornice from the east stair",
            "identifiers": [{"value": "BROWSER-0001"}],
            "materials": ["plaster"],
        },
    )
    assert made.status_code == 201, made.text
    object_id, object_iri = made.json()["id"], made.json()["iri"]

    sign_in(page, site.url, site.secrets["curator"])
    # upload: the file chosen in the page, its bytes, ingest and analysis followed to the end
    page.goto(f"{site.url}/upload?object={object_id}")
    assert_accessible(page)
    page.set_input_files("#files", str(_new_scan_file(tmp_path)))
    item = page.locator("#uploads li[data-file]")
    item.locator("a", has_text="open the scan").wait_for(timeout=180_000)
    assert item.get_attribute("data-state") == "ready"
    scan_id = item.get_attribute("data-scan")
    # a refused file says why, in words
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid nothing\nendsolid nothing\n")
    page.set_input_files("#files", str(bad))
    refused = page.locator('#uploads li[data-file="broken.stl"]')
    refused.locator(".problem").wait_for(timeout=60_000)
    assert refused.locator(".problem").inner_text().strip()

    # the scan in 3D: the canvas draws the model; the saliency overlay changes its colours
    item.locator("a", has_text="open the scan").click()
    page.wait_for_url(re.compile(rf"/view/scans/{scan_id}"))
    viewer = page.locator("#viewer")
    page.wait_for_function("document.getElementById('viewer').dataset.state === 'ready'",
                           timeout=30_000)  # fmt: skip
    canvas = page.locator("#viewer-canvas")
    own = canvas.screenshot()
    assert drawn_fraction(own) > 0.05, "the model covers part of the canvas"
    page.get_by_label("Saliency overlay (warm = salient)").check()
    page.wait_for_timeout(300)
    assert viewer.get_attribute("data-overlay") == "saliency"
    assert canvas.screenshot() != own
    # its similar scans, with pictures and distances
    page.locator("#similar .card").first.wait_for(timeout=60_000)
    assert "distance" in page.locator("#similar .card").first.inner_text()
    assert_accessible(page)

    # the suggestion for it: accepted in one click; the record then shows the term
    settle(site.url, curator)
    page.goto(f"{site.url}/suggestions")
    assert_accessible(page)
    pending = httpx.get(
        f"{site.url}/assignments", params={"status": "pending", "limit": 500}, headers=curator
    ).json()
    mine = [
        a
        for a in pending
        if a["facet"] == "patterns" and (a["object_id"] == object_id or a["scan_id"] == scan_id)
    ]
    seen = [(a["facet"], a["object_id"], a["scan_id"], a["term"]) for a in pending]
    assert mine, f"no pattern suggested for the new scan; pending: {seen}"
    card = page.locator(f"#s-{mine[0]['id']}")
    assert card.count() == 1, "the suggestion is on the review page"
    term = card.first.locator(".term-label").inner_text().strip()
    card.first.get_by_role("button", name=re.compile("^Accept")).click()
    page.wait_for_function(
        "id => document.getElementById('s-' + id).dataset.status === 'accepted'",
        arg=card.first.get_attribute("data-id"),
    )
    page.goto(f"{site.url}/view/objects/{object_id}")
    assert term in page.locator("dl.record").inner_text()
    assert page.locator(f'a[href="/view/scans/{scan_id}"]').count() == 1

    # SPARQL: the editor's query finds the accepted pattern on the object
    page.goto(f"{site.url}/sparql")
    assert_accessible(page)
    query = (
        "PREFIX crm: <http://www.cidoc-crm.org/cidoc-crm/>\n"
        f"SELECT ?pattern WHERE {{ <{object_iri}> crm:P65_shows_visual_item ?item .\n"
        "  ?item crm:P2_has_type ?pattern }"
    )
    page.evaluate(
        "q => { const t = window.heritageYasgui.getTab(); t.setQuery(q); t.query(); }", query
    )
    results = page.locator(".yasr table")
    results.wait_for(timeout=30_000)
    assert term.replace(" ", "-") in results.inner_text()
    assert_accessible(page)  # YASR's results markup too

    # fabrication: a motif ordered from the scan; its STL downloads and is a closed solid
    page.goto(f"{site.url}/view/scans/{scan_id}/fabricate")
    assert_accessible(page)
    page.get_by_label("Product").select_option("motif")
    page.get_by_role("button", name="Order", exact=True).click()
    link = page.locator("#result a", has_text="STL").first
    link.wait_for(timeout=180_000)
    with page.expect_download() as download:
        link.click()
    stl = tmp_path / "motif.stl"
    download.value.save_as(stl)
    solid: Any = trimesh.load(stl, force="mesh")
    assert solid.is_watertight and solid.volume > 0
    assert page.locator("#result img").count() >= 1
