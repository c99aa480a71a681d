"""Bulk import of the collection spreadsheet, from the command line and over HTTP."""

from __future__ import annotations

import subprocess
import sys

from tests.support.serve import REPO_ROOT

GOOD_CSV = """identifier,kind,title,description,historical marks,designer/maker,dates,material,technique,style,pattern names,storage location,installation locations,made from
GJS-B-101,buck,Buck 101,Carved buck,,George Jackson and Sons,c. 1815,hardwood,carving,,,Store A,,
GJS-M-101,mould,Mould 101,Plaster mould,,George Jackson and Sons,1816-1818,Plaster,casting,,,Store A,,GJS-B-101
GJS-C-101,moulding,Cornice 101,Egg and dart cornice,pencilled 'No. 7',George Jackson and Sons,1820-05-01/1821,plaster,casting,Regency,Egg and dart,Store B,No. 7 Royal Crescent; No. 9 Royal Crescent,GJS-M-101
GJS-C-102,,,Bead and reel frieze,,George Jackson and Sons,1822,composition plaster,,regency,bead and reel; dentil,Store B,,GJS-M-101
"""

BAD_CSV = """identifier,dates,material,pattern names,made from
X-1,1820,plaster,egg and dart,
X-2,someday,plaster,,
X-3,1820,unobtainium,zigzag,
X-1,1821,plaster,,
X-5,1820,plaster,,NOPE-9
X-6,1820,plaster,,X-1
"""


def _run(stack, *args: str):  # type: ignore[no-untyped-def]
    return subprocess.run(
        [sys.executable, "-m", "service.cli", *args],
        env=stack.child_env(),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )


def test_dry_run_reports_every_bad_row_with_its_line(stack, settings, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bad.csv"
    path.write_text(BAD_CSV)
    result = _run(stack, "import", str(path), "--dry-run")
    assert result.returncode == 1
    report = result.stderr
    assert "line 3, dates: cannot read the date 'someday'" in report
    assert "line 4, materials: unknown materials term 'unobtainium'" in report
    assert "line 4, patterns: unknown patterns term 'zigzag'" in report
    assert "line 5, identifier: 'X-1' is already on line 2" in report
    assert "line 6, made_from: no object 'NOPE-9'" in report


def test_cli_import_is_complete_and_resumable(stack, client, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "good.csv"
    path.write_text(GOOD_CSV)
    first = _run(stack, "import", str(path))
    assert first.returncode == 0, first.stderr
    assert "imported 4 record(s); 0 graph(s) pending" in first.stdout
    objects = {
        o["record"]["identifiers"][0]["value"]: o for o in client.get("/objects").json()["items"]
    }
    cornice = objects["GJS-C-101"]["record"]
    assert cornice["patterns"] == ["egg-and-dart"] and cornice["style"] == "regency"
    assert cornice["installation_locations"] == ["No. 7 Royal Crescent", "No. 9 Royal Crescent"]
    assert cornice["production_date"] == {"begin": "1820-05-01", "end": "1821"}
    assert cornice["made_from"] == objects["GJS-M-101"]["id"]
    assert objects["GJS-C-102"]["record"]["kind"] == "moulding"
    graph = client.app.state.triple_store.get_graph(objects["GJS-C-101"]["iri"])
    assert graph is not None and len(graph) > 20
    again = _run(stack, "import", str(path))  # as after an interruption: nothing twice
    assert again.returncode == 0 and "0 to import, 4 already imported" in again.stdout
    assert client.get("/objects").json()["total"] == 4


def test_http_import_validates_first_then_imports(client, auth) -> None:  # type: ignore[no-untyped-def]
    headers = auth("curator") | {"Content-Type": "text/csv"}
    bad = client.post("/objects/import", headers=headers, content=BAD_CSV.encode())
    assert bad.status_code == 422
    problems = bad.json()["problems"]
    assert {p["line"] for p in problems} == {3, 4, 5, 6, 7}
    # a moulding "made from" a moulding: the vocabulary's production chain, as the shapes say
    (chain,) = [p for p in problems if p["line"] == 7]
    assert "a moulding is made from a mould, but 'X-1' is a moulding" in chain["message"]
    assert client.get("/objects").json()["total"] == 0
    dry = client.post(
        "/objects/import", params={"dry_run": True}, headers=headers, content=GOOD_CSV.encode()
    )
    assert dry.status_code == 200 and dry.json()["to_import"] == 4
    assert client.get("/objects").json()["total"] == 0
    done = client.post("/objects/import", headers=headers, content=GOOD_CSV.encode())
    assert done.status_code == 201 and done.json()["created"] == 4
    assert client.get("/objects").json()["total"] == 4


def test_a_designer_column_is_the_designer_not_the_maker(client, auth) -> None:  # type: ignore[no-untyped-def]
    csv_text = (
        "identifier,kind,title,designer/maker,designer,material\n"
        "GJS-B-201,buck,Buck 201,George Jackson and Sons,Robert Adam,hardwood\n"
    )
    headers = auth("curator") | {"Content-Type": "text/csv"}
    done = client.post("/objects/import", headers=headers, content=csv_text.encode())
    assert done.status_code == 201, done.text
    (item,) = client.get("/objects").json()["items"]
    assert item["record"]["maker"] == {"name": "George Jackson and Sons", "kind": "group"}
    assert item["record"]["designer"] == {"name": "Robert Adam", "kind": "person"}
