"""The pages, as HTML over HTTP: what each visitor sees, the facets' counts, signing in and
its CSRF token, and that nothing a page needs comes from another site."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import pytest
from fastapi.testclient import TestClient

from tests.service.test_objects import Auth, buck_record, chain, create, moulding_record

BROWSER = {"Accept": "text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8"}


class Links(HTMLParser):
    """Every URL a page loads or links to, and its form fields."""

    def __init__(self) -> None:
        super().__init__()
        self.loads: list[str] = []
        self.links: list[str] = []
        self.inputs: list[dict[str, str | None]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        found = dict(attrs)
        if tag in ("script", "img") and found.get("src"):
            self.loads.append(str(found["src"]))
        if tag == "link" and found.get("href"):
            self.loads.append(str(found["href"]))
        if tag == "a" and found.get("href"):
            self.links.append(str(found["href"]))
        if tag == "input":
            self.inputs.append(found)


def parsed(html: str) -> Links:
    links = Links()
    links.feed(html)
    return links


def sign_in_form(client: TestClient, target: str = "/") -> dict[str, str]:
    """The sign-in form's fields, as the page gives them (its token set in its cookie too)."""
    form = client.get("/sign-in", headers=BROWSER)
    fields = {str(i["name"]): str(i.get("value") or "") for i in parsed(form.text).inputs}
    assert fields["csrf_token"], "the form carries its token"
    return fields | {"next": target}


def sign_in(client: TestClient, secret: str) -> str:
    """Sign in through the form; returns the page's CSRF token."""
    fields = sign_in_form(client) | {"key": secret}
    response = client.post("/sign-in", data=fields, follow_redirects=False)
    assert response.status_code == 303, response.text
    cookie = response.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    page = client.get("/", headers=BROWSER).text
    token = re.search(r'<meta name="csrf-token" content="([0-9a-f]+)">', page)
    assert token is not None
    return token.group(1)


def test_the_collection_page_counts_facets_and_filters(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    other = moulding_record(mould["id"], accession="GJS-C-002")
    other |= {"title": "Plain cornice", "patterns": [], "motifs": [], "style": "greek-revival"}
    create(client, auth, other)
    page = client.get("/", headers=BROWSER)
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    assert "4 objects" in page.text
    # a facet's count: two mouldings, one buck, one mould
    assert re.search(r"moulding <span class=\"count\">2</span>", page.text)
    chosen = client.get("/?kind=moulding&pattern=egg-and-dart", headers=BROWSER).text
    assert "1 object," in chosen and "Egg and dart cornice, drawing room" in chosen
    assert "Plain cornice" not in chosen
    # within a chosen facet the other values still count (any of a facet's values)
    assert re.search(r"buck <span class=\"count\">1</span>", chosen) is None
    dated = client.get("/?from=1816&to=1817", headers=BROWSER).text
    assert "1 object," in dated and "Buck for an egg and dart cornice" in dated
    words = client.get("/?q=plain", headers=BROWSER).text
    assert "1 object," in words and "Plain cornice" in words


def test_a_withheld_maker_is_neither_shown_nor_counted(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    record = buck_record() | {"field_visibility": {"maker": "private"}}
    create(client, auth, record)
    anonymous = client.get("/", headers=BROWSER).text
    assert "George Jackson" not in anonymous
    curator = client.get("/", headers={**BROWSER, **auth("curator")}).text
    assert 'George Jackson and Sons <span class="count">1</span>' in curator


def test_a_private_object_is_not_on_the_page_nor_counted(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    create(client, auth, buck_record() | {"visibility": "private"})
    create(client, auth, buck_record("GJS-B-002") | {"title": "Public buck"})
    anonymous = client.get("/", headers=BROWSER).text
    assert "1 object," in anonymous and "Public buck" in anonymous
    assert "Buck for an egg" not in anonymous
    assert re.search(r"buck <span class=\"count\">1</span>", anonymous)


def test_the_object_page_shows_the_record_and_its_chain(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    page = client.get(f"/view/objects/{mould['id']}", headers=BROWSER)
    assert page.status_code == 200
    links = parsed(page.text).links
    assert f"/view/objects/{buck['id']}" in links and f"/view/objects/{moulding['id']}" in links
    moulding_page = client.get(f"/view/objects/{moulding['id']}", headers=BROWSER).text
    assert "egg and dart" in moulding_page and "http://vocab.getty.edu/aat/" in moulding_page
    turtle = client.get(f"/view/objects/{moulding['id']}/record.ttl")
    assert turtle.headers["content-type"].startswith("text/turtle")
    assert "attachment" in turtle.headers["content-disposition"]
    assert "E22_Human-Made_Object" in turtle.text
    as_json = client.get(f"/view/objects/{moulding['id']}/record.json").json()
    assert as_json["record"]["title"] == moulding["record"]["title"]
    assert client.get(f"/view/objects/{moulding['id']}/record.exe").status_code == 422


def test_a_browser_following_an_iri_is_sent_to_its_page(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    iri = buck["iri"]
    assert iri.endswith(f"/objects/{buck['id']}")
    opened = client.get(f"/objects/{buck['id']}", headers=BROWSER, follow_redirects=False)
    assert opened.status_code == 303
    assert opened.headers["location"] == f"/view/objects/{buck['id']}"
    assert "Accept" in opened.headers["vary"]
    # programs get what they got before: JSON by default and for */*, RDF when asked
    assert client.get(f"/objects/{buck['id']}").headers["content-type"] == "application/json"
    anything = client.get(f"/objects/{buck['id']}", headers={"Accept": "*/*"})
    assert anything.headers["content-type"] == "application/json"
    turtle = client.get(f"/objects/{buck['id']}", headers={"Accept": "text/turtle"})
    assert turtle.headers["content-type"].startswith("text/turtle")
    # a browser may not see a private one's page by this way either
    hidden = create(client, auth, buck_record("GJS-B-009") | {"visibility": "private"})
    assert client.get(f"/objects/{hidden['id']}", headers=BROWSER).status_code == 404


def test_a_missing_object_is_an_html_404_page(client) -> None:  # type: ignore[no-untyped-def]
    page = client.get("/view/objects/nope", headers=BROWSER)
    assert page.status_code == 404
    assert page.headers["content-type"].startswith("text/html")
    assert "no object nope" in page.text
    # an address no route serves, opened by a browser, is a page too; the API stays JSON
    assert client.get("/nowhere", headers=BROWSER).headers["content-type"].startswith("text/html")
    assert client.get("/objects/nope").headers["content-type"] == "application/problem+json"


def test_signing_in_keeps_the_key_in_a_cookie_and_writes_need_the_csrf_token(  # type: ignore[no-untyped-def]
    client, api_keys: dict[str, str]
) -> None:
    token = sign_in(client, api_keys["curator"])
    page = client.get("/", headers=BROWSER).text
    assert "Signed in as" in page and 'href="/upload"' in page
    # the cookie alone does not write: a page's script sends the token
    record = buck_record()
    refused = client.post("/objects", json=record)
    assert refused.status_code == 403 and "CSRF" in refused.json()["detail"]
    assert (
        client.post("/objects", json=record, headers={"X-CSRF-Token": "0" * 40}).status_code == 403
    )
    made = client.post("/objects", json=record, headers={"X-CSRF-Token": token})
    assert made.status_code == 201, made.text
    # signing out needs the token too, then the cookie is gone
    assert client.post("/sign-out", data={"csrf_token": "bad"}).status_code == 403
    out = client.post("/sign-out", data={"csrf_token": token}, follow_redirects=False)
    assert out.status_code == 303
    assert "Sign in" in client.get("/", headers=BROWSER).text


def test_a_wrong_key_does_not_sign_in(client) -> None:  # type: ignore[no-untyped-def]
    fields = sign_in_form(client) | {"key": "nope"}
    response = client.post("/sign-in", data=fields, follow_redirects=False)
    assert response.status_code == 401
    assert "does not sign in" in response.text
    assert "heritage_key" not in response.headers.get("set-cookie", "")


def test_another_sites_sign_in_form_does_not_sign_in(client, api_keys) -> None:  # type: ignore[no-untyped-def]
    """Login CSRF: a form on another site posting the other site's key. Its post carries no
    sign-in cookie (SameSite=Strict), or a token that is not the cookie's."""
    key = api_keys["researcher"]
    bare = client.post("/sign-in", data={"key": key, "next": "/"}, follow_redirects=False)
    assert bare.status_code == 403 and "another site" in bare.text
    assert "heritage_key" not in bare.headers.get("set-cookie", "")
    fields = sign_in_form(client) | {"key": key, "csrf_token": "x" * 43}
    forged = client.post("/sign-in", data=fields, follow_redirects=False)
    assert forged.status_code == 403
    assert "Signed in as" not in client.get("/", headers=BROWSER).text
    # the refusal offers a fresh form that does sign in
    assert sign_in(client, key)


@pytest.mark.parametrize("target", ["https://evil.example/", "//evil.example/x", "javascript:x"])
def test_signing_in_never_sends_the_visitor_to_another_site(client, api_keys, target) -> None:  # type: ignore[no-untyped-def]
    fields = sign_in_form(client, target) | {"key": api_keys["researcher"]}
    response = client.post("/sign-in", data=fields, follow_redirects=False)
    assert response.headers["location"] == "/"


def test_a_revoked_key_in_the_cookie_is_signed_out(client, api_keys, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    sign_in(client, api_keys["researcher"])
    me = client.get("/keys/me").json()
    assert client.delete(f"/keys/{me['id']}", headers=auth("admin")).status_code == 200
    page = client.get("/", headers=BROWSER)
    assert page.status_code == 200 and "Signed in as" not in page.text


@pytest.mark.parametrize("path", ["/", "/docs", "/sparql", "/sign-in", "/licences"])
def test_every_page_loads_only_from_this_site(client, path: str) -> None:  # type: ignore[no-untyped-def]
    page = client.get(path, headers=BROWSER)
    assert page.status_code == 200, page.text
    assert '<html lang="en">' in page.text  # what a screen reader speaks it in
    loads = parsed(page.text).loads
    assert loads, "the page loads its own assets"
    for url in loads:
        assert url.startswith("/"), f"{path} loads {url} from elsewhere"
        assert client.get(url).status_code == 200, url


def test_sparql_answers_programs_and_shows_browsers_the_editor(client) -> None:  # type: ignore[no-untyped-def]
    editor = client.get("/sparql", headers=BROWSER)
    assert editor.headers["content-type"].startswith("text/html")
    assert "yasgui" in editor.text and "egg and dart mouldings" in editor.text
    assert client.get("/sparql").status_code == 400  # a program without a query: as before
    answer = client.get("/sparql", params={"query": "ASK { ?s ?p ?o }"}, headers=BROWSER)
    assert answer.status_code == 200 and not answer.headers["content-type"].startswith("text/html")


def test_the_licences_page_lists_every_vendored_package(client) -> None:  # type: ignore[no-untyped-def]
    page = client.get("/licences", headers=BROWSER).text
    from service.web.tool_pages import vendored

    for package in vendored():
        assert package["name"] in page and package["version"] in page


# Every page, classified by hand as the API's routes are (tests/service/test_access.py): a new
# page fails this test until it is listed. None: anyone; else the permissions that open it.
PAGES: dict[tuple[str, str], tuple[str, ...] | None] = {
    ("GET", "/"): None,
    ("GET", "/view/objects/{object_id}"): None,
    ("GET", "/view/objects/{object_id}/record.{extension}"): None,
    ("GET", "/view/scans/{scan_id}"): None,
    ("GET", "/view/scans/{scan_id}/fabricate"): ("fabricate", "write_collection"),
    ("GET", "/upload"): ("write_collection",),
    ("GET", "/suggestions"): ("write_collection",),
    ("GET", "/sign-in"): None,
    ("POST", "/sign-in"): None,
    ("POST", "/sign-out"): None,
    ("GET", "/docs"): None,
    ("GET", "/licences"): None,
}
ROLES_OF = {  # written out, as in tests/service/test_access.py
    "write_collection": {"curator", "admin"},
    "fabricate": {"fabricator", "admin"},
}


def _page_routes() -> set[tuple[str, str]]:
    from fastapi.routing import APIRoute

    from service.app import WEB_ROUTERS

    return {
        (method, route.path)
        for router in WEB_ROUTERS
        for route in router.routes
        if isinstance(route, APIRoute)
        for method in route.methods - {"HEAD"}
    }


def test_every_page_is_classified() -> None:
    assert _page_routes() == set(PAGES)


@pytest.mark.parametrize("path", sorted(p for (m, p), needs in PAGES.items() if needs))
def test_a_page_for_some_roles_asks_the_others_to_sign_in(client, auth: Auth, path: str) -> None:  # type: ignore[no-untyped-def]
    url = path.replace("{scan_id}", "00000000-0000-0000-0000-000000000000")
    signed_out = client.get(url, headers=BROWSER)
    assert signed_out.status_code == 401
    assert signed_out.headers["content-type"].startswith("text/html")
    assert "/sign-in?next=" in signed_out.text
    allowed = set().union(*(ROLES_OF[p] for p in PAGES[("GET", path)] or ()))
    for role in ("curator", "researcher", "fabricator", "admin"):
        status = client.get(url, headers={**BROWSER, **auth(role)}).status_code
        assert (status != 403) if role in allowed else (status == 403), (role, status)


def test_imported_records_are_counted_like_created_ones(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    from tests.service.test_import import GOOD_CSV

    headers = auth("curator") | {"Content-Type": "text/csv"}
    assert client.get("/", headers=BROWSER).text.count('class="card"') == 0  # built while empty
    done = client.post("/objects/import", headers=headers, content=GOOD_CSV.encode())
    assert done.status_code == 201, done.text
    page = client.get("/", headers=BROWSER).text  # the index follows the bulk insert
    assert "4 objects" in page
    assert re.search(r"dentil <span class=\"count\">1</span>", page)
    assert re.search(r"George Jackson and Sons <span class=\"count\">4</span>", page)
    dated = client.get("/?from=1819&to=1819", headers=BROWSER).text
    assert "0 objects" in dated
    assert "1 object," in client.get("/?from=1822&to=1822", headers=BROWSER).text


def test_the_search_form_as_a_browser_sends_it(client, auth: Auth) -> None:  # type: ignore[no-untyped-def]
    create(client, auth, buck_record())
    # empty inputs are sent as empty values: no bound, not an error
    page = client.get("/?q=&from=&to=&kind=buck", headers=BROWSER)
    assert page.status_code == 200 and "1 object," in page.text
    bad = client.get("/?from=soon", headers=BROWSER)
    assert bad.status_code == 422 and "from must be a year" in bad.text
    assert bad.headers["content-type"].startswith("text/html")


def test_a_signed_in_visitor_may_sign_in_with_another_key(client, api_keys) -> None:  # type: ignore[no-untyped-def]
    sign_in(client, api_keys["researcher"])
    sign_in(client, api_keys["curator"])
    assert "(curator)" in client.get("/", headers=BROWSER).text


def test_every_file_the_pages_serve_is_in_the_package_data() -> None:
    """`pip install .` (not editable) ships only what pyproject.toml's package data lists:
    a new kind of file under service/web would be missing from an installed service."""
    import fnmatch
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    patterns = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["service.web"]
    web = root / "service" / "web"
    files = [
        p.relative_to(web).as_posix()
        for p in web.rglob("*")
        if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts
    ]
    assert files

    def matches(path: str, pattern: str) -> bool:  # as setuptools globs: * stays in a folder
        parts, wanted = path.split("/"), pattern.split("/")
        return len(parts) == len(wanted) and all(map(fnmatch.fnmatchcase, parts, wanted))

    missing = [f for f in files if not any(matches(f, pat) for pat in patterns)]
    assert missing == []
