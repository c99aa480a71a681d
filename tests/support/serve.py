"""``heritage serve`` as a child process, for end-to-end tests and benchmarks."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import httpx

from service.settings import Settings

REPO_ROOT = Path(__file__).resolve().parents[2]


def wait_for(
    predicate: Callable[[], object],
    timeout: float = 60.0,
    interval: float = 0.1,
    what: str = "condition",
) -> object:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise TimeoutError(f"timed out after {timeout}s waiting for {what}")


def store_pid(data_dir: Path) -> int:
    """The pid of the embedded store child of a `heritage serve` on ``data_dir``."""
    location = str(data_dir / "oxigraph").encode()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                argv = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"service.rdf.store_server" in argv and location in argv:
                return int(entry.name)
    raise LookupError(f"no store serving {location.decode()}")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Serve:
    """``heritage serve`` in its own process group, with the embedded defaults."""

    def __init__(self, data_dir: Path, log: Path, **env: str) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        clean = {k: v for k, v in os.environ.items() if not k.startswith("HERITAGE_")}
        self.env = {
            **clean,
            "PYTHONPATH": str(REPO_ROOT),
            "HERITAGE_DATA_DIR": str(data_dir),
            "HERITAGE_JOB_SWEEP_SECONDS": "0.5",
            **env,
        }
        self.log_path = log
        self._log = open(log, "ab")  # noqa: SIM115
        self.process = subprocess.Popen(
            [sys.executable, "-m", "service.cli", "serve", "--port", str(self.port)],
            cwd=REPO_ROOT,
            env=self.env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        wait_for(self._healthy, timeout=60, what=f"serve on {self.url}")

    def _healthy(self) -> bool:
        if self.process.poll() is not None:
            raise RuntimeError(f"serve exited:\n{self.log_path.read_text()}")
        try:
            return httpx.get(f"{self.url}/health", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    def secret(self, role: str, name: str = "") -> str:
        """A new key's secret, from the CLI."""
        out = subprocess.run(
            [sys.executable, "-m", "service.cli", "keys", "create", "--role", role,
             *(["--name", name] if name else [])],
            env=self.env, capture_output=True, text=True, check=True, cwd=REPO_ROOT,
        )  # fmt: skip
        return out.stdout.strip()

    def key(self, role: str) -> dict[str, str]:
        """A new key from the CLI, as an Authorization header."""
        return {"Authorization": f"Bearer {self.secret(role)}"}

    def settings(self) -> Settings:
        """This service's settings, as a command on its machine would read them (the
        embedded store found by its address file)."""
        fields = {
            k.removeprefix("HERITAGE_").lower(): v
            for k, v in self.env.items()
            if k.startswith("HERITAGE_")
        }
        fields.setdefault("base_iri", f"{self.url}/")  # as `serve` names its IRIs unset
        address = Path(self.env["HERITAGE_DATA_DIR"]) / "store.address"
        if "sparql_url" not in fields and address.is_file():
            fields["sparql_url"] = address.read_text().strip()
        return Settings(**fields)

    def kill(self) -> None:
        """SIGKILL the service, its workers and its store at once, as a power cut would."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self._log.close()

    def stop(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(40)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._log.close()
