"""The embedded store of ``heritage serve``: nobody but the service's user can reach it (no TCP
port, a socket in a 0700 directory), and a query nobody reads any more stops evaluating."""

from __future__ import annotations

import os
import pwd
import socket
import stat
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from service.rdf import EmbeddedStoreProcess, StoreUnavailable, TripleStore
from service.rdf.endpoints import SOCKET_BASE_URL, split_store_url
from service.rdf.store_server import bind_private_socket
from tests.support.serve import cpu_seconds, wait_for

EX = "https://heritage.example/"
# 3,000 triples joined with themselves: 9 million rows, produced one by one
CROSS_PRODUCT = "SELECT * WHERE { GRAPH ?g { ?a ?p ?b . ?c ?q ?d } }"


@pytest.fixture(scope="module")
def embedded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[EmbeddedStoreProcess]:
    location = tmp_path_factory.mktemp("embedded") / "db"
    with EmbeddedStoreProcess(location, timeout_seconds=30) as process:
        with TripleStore.for_oxigraph(process.url) as store:
            store.put_graph(
                f"{EX}graph/many",
                "".join(f'<{EX}s{i}> <{EX}p> "{i}" .\n' for i in range(3000)).encode(),
            )
        yield process


def _listening_tcp_inodes() -> set[str]:
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as rows:
            next(rows)
            for row in rows:
                fields = row.split()
                if fields[3] == "0A":  # LISTEN
                    inodes.add(fields[9])
    return inodes


def _socket_inodes(pid: int) -> set[str]:
    found = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except FileNotFoundError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            found.add(target[len("socket:[") : -1])
    return found


def test_the_store_has_no_tcp_port_and_a_private_socket(embedded: EmbeddedStoreProcess) -> None:
    assert embedded.process is not None
    assert not _socket_inodes(embedded.process.pid) & _listening_tcp_inodes()
    assert embedded.url.startswith("unix:")
    assert stat.S_IMODE(embedded.socket_path.parent.stat().st_mode) == 0o700
    assert stat.S_IMODE(embedded.socket_path.stat().st_mode) == 0o600
    assert split_store_url(embedded.url) == (SOCKET_BASE_URL, str(embedded.socket_path))


def _connect_as(path: Path, user: pwd.struct_passwd | None) -> str:
    """Connect to the socket from a forked child, as ``user`` (None: as we are)."""
    child = os.fork()
    if child == 0:  # only system calls here, then _exit: nothing of pytest runs twice
        outcome = 3
        try:
            if user is not None:
                os.setgroups([])
                os.setgid(user.pw_gid)
                os.setuid(user.pw_uid)
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as client:
                client.connect(str(path))
            outcome = 0
        except PermissionError:
            outcome = 1
        except BaseException:
            outcome = 2
        os._exit(outcome)
    _, status = os.waitpid(child, 0)
    return {0: "connected", 1: "permission denied", 2: "failed"}.get(
        os.waitstatus_to_exitcode(status), "crashed"
    )


@pytest.mark.skipif(os.geteuid() != 0, reason="only root can become another user")
def test_another_local_user_cannot_connect(embedded: EmbeddedStoreProcess) -> None:
    """What any user of the machine could do to ``oxigraph serve`` on loopback is write a
    graph; to the embedded store the connection itself is refused."""
    assert _connect_as(embedded.socket_path, None) == "connected"
    assert _connect_as(embedded.socket_path, pwd.getpwnam("nobody")) == "permission denied"


def test_a_socket_in_an_open_directory_is_refused(tmp_path: Path) -> None:
    open_dir = tmp_path / "open"
    open_dir.mkdir(mode=0o755)
    open_dir.chmod(0o755)
    with pytest.raises(PermissionError, match="0700"):
        bind_private_socket(open_dir / "store.sock")
    private = tmp_path / "private"
    private.mkdir(mode=0o700)
    (private / "store.sock").write_bytes(b"")  # left by a killed predecessor: replaced
    listener = bind_private_socket(private / "store.sock")
    try:
        assert stat.S_IMODE((private / "store.sock").stat().st_mode) == 0o600
    finally:
        listener.close()


def _store_idle(pid: int) -> bool:
    before = cpu_seconds(pid)
    time.sleep(0.3)
    return cpu_seconds(pid) - before < 0.05


def test_a_reader_that_goes_away_stops_the_evaluation(embedded: EmbeddedStoreProcess) -> None:
    assert embedded.process is not None
    pid = embedded.process.pid
    transport = httpx.HTTPTransport(uds=str(embedded.socket_path))
    with (
        httpx.Client(transport=transport, timeout=30) as client,
        client.stream(
            "POST",
            f"{SOCKET_BASE_URL}/query",
            data={"query": CROSS_PRODUCT},
            headers={"Accept": "text/tab-separated-values"},
        ) as answer,
    ):
        assert answer.status_code == 200
        chunks = answer.iter_raw()
        assert next(chunks).startswith(b"?a\t?b")
        # while nobody reads, the writer waits (1 MiB ahead at most): no CPU, no memory
        wait_for(lambda: _store_idle(pid), timeout=10, what="the writer waiting for us")
        before, until = cpu_seconds(pid), time.monotonic() + 0.5
        while time.monotonic() < until:
            next(chunks)
        assert cpu_seconds(pid) - before > 0.1  # reading, the store evaluates
        # closed long before the 9 millionth row
    wait_for(lambda: _store_idle(pid), timeout=10, what="an idle store after the reader left")
    with TripleStore.for_oxigraph(embedded.url) as store:
        assert store.ask("ASK { GRAPH ?g { ?s ?p ?o } }")


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise LookupError(pid)


def test_a_cut_answer_frees_what_its_query_held(embedded: EmbeddedStoreProcess) -> None:
    """A 1 MB VALUES query holds ~50 MB while it is evaluated; three answers left after a few
    chunks give all of it back (results dropped on the wrong thread were leaked: +50 MB each)."""
    assert embedded.process is not None
    pid = embedded.process.pid
    values = "SELECT * WHERE { VALUES ?x { " + "1 " * 500_000 + "} }"
    with TripleStore.for_oxigraph(embedded.url, timeout_seconds=60) as store:
        store.ask("ASK {}")
        start = _rss_mb(pid)
        for _ in range(3):
            with store.stream_query(values, accept="text/tab-separated-values") as answer:
                chunks = answer.iter_raw()
                for _ in range(5):
                    next(chunks)
        assert store.ask("ASK {}")  # the store answers, and has finished the cut ones
        # (with one malloc arena a few MB stay; a leak was 150 MB, other arenas kept 25)
        wait_for(
            lambda: _rss_mb(pid) < start + 15,
            timeout=10,
            what=f"the memory given back (from {start:.0f} MB, now {_rss_mb(pid):.0f})",
        )
    assert "unsendable" not in embedded.log_text()


def test_past_its_deadline_an_answer_is_aborted_and_the_store_idles(tmp_path: Path) -> None:
    """Cut at the deadline, the transfer is aborted: a client never takes the rows it got for
    the whole answer."""
    with EmbeddedStoreProcess(tmp_path / "db", timeout_seconds=1) as process:
        assert process.process is not None
        pid = process.process.pid
        with TripleStore.for_oxigraph(process.url, timeout_seconds=60) as store:
            store.put_graph(
                f"{EX}graph/many",
                "".join(f'<{EX}s{i}> <{EX}p> "{i}" .\n' for i in range(3000)).encode(),
            )
            with pytest.raises(StoreUnavailable, match="RemoteProtocolError|incomplete"):
                store.query(CROSS_PRODUCT, accept="text/tab-separated-values")
            wait_for(lambda: _store_idle(pid), timeout=10, what="an idle store")
            assert store.ask("ASK { GRAPH ?g { ?s ?p ?o } }")


def test_the_address_survives_a_restart_and_stop_removes_the_socket(tmp_path: Path) -> None:
    process = EmbeddedStoreProcess(tmp_path / "db").start()
    try:
        url, socket_dir = process.url, process.socket_dir
        with TripleStore.for_oxigraph(url) as store:
            store.put_graph(f"{EX}kept", f'<{EX}a> <{EX}p> "kept" .\n'.encode())
            assert process.process is not None
            process.process.kill()
            process.restart()
            assert process.url == url
            kept = store.get_graph(f"{EX}kept")
            assert kept is not None and len(kept) == 1
    finally:
        process.stop()
    assert socket_dir is not None and not socket_dir.exists()
