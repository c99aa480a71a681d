"""The scaled-out deployment files describe something that can run: every service has a
healthcheck or is a one-off, and every command is a real `heritage` sub-command."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

from service.cli import build_parser
from service.jobs.kinds import EMBEDDED_WORKER_GROUPS, QUEUES
from service.settings import Settings

REPO_ROOT = Path(__file__).resolve().parent.parent


def _compose() -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((REPO_ROOT / "docker-compose.yml").read_text())


def test_compose_runs_api_workers_database_and_broker_with_healthchecks() -> None:
    services = _compose()["services"]
    assert {"api", "worker", "postgres", "redis", "migrate", "triplestore"} <= set(services)
    for name, service in services.items():
        if name != "migrate":
            assert "healthcheck" in service, name
    assert services["api"]["depends_on"]["migrate"]["condition"] == "service_completed_successfully"
    assert services["worker"]["deploy"]["replicas"]


def test_compose_routes_the_queues_as_the_embedded_mode_does() -> None:
    """Ingest on a worker of its own, the rest on the others: no queue is left unserved and
    none is served by both (service.jobs.kinds.EMBEDDED_WORKER_GROUPS)."""
    services = _compose()["services"]
    served = {}
    for name in ("worker-ingest", "worker"):
        command = services[name]["command"]
        served[name] = tuple(command[command.index("--queues") + 1].split(","))
    assert set(served.values()) == set(EMBEDDED_WORKER_GROUPS.values())
    assert sorted(q for queues in served.values() for q in queues) == sorted(QUEUES)


STORES = {"triplestore", "triplestore-restricted", "triplestore-public"}  # docs/access.md


def test_only_the_api_reaches_the_triple_stores_in_compose() -> None:
    compose = _compose()
    services = compose["services"]
    for name in STORES:
        store = services[name]
        assert "ports" not in store  # nothing published to the host's network
        assert store["networks"] == ["store"]
        assert store["volumes"][0].split(":")[1] == "/store"
    assert len({services[name]["volumes"][0] for name in STORES}) == 3  # a dataset each
    assert compose["networks"]["store"]["internal"] is True
    members = {name for name, service in services.items() if "store" in service.get("networks", [])}
    assert members == STORES | {"api"}
    env = compose["x-heritage-env"]
    assert env["HERITAGE_SPARQL_PUBLIC_URL"] == "http://triplestore-public:7878"
    assert env["HERITAGE_SPARQL_RESTRICTED_URL"] == "http://triplestore-restricted:7878"


def test_compose_commands_are_heritage_commands() -> None:
    parser = build_parser()
    for service in _compose()["services"].values():
        command = service.get("command")
        if command and command[0] == "heritage":
            parser.parse_args(command[1:])  # exits (fails the test) on an unknown option


def test_compose_environment_is_valid_settings() -> None:
    env = _compose()["x-heritage-env"]
    settings = Settings(**{k.removeprefix("HERITAGE_").lower(): v for k, v in env.items()})
    assert settings.database_url.startswith("postgresql+psycopg://")
    assert settings.broker_url.startswith("redis://") and not settings.embedded_worker


RUN_COMMANDS = (
    "pip install -r requirements/run.txt && pip install --no-deps --no-build-isolation .\n"
    "heritage serve\n"
)
TEST_INSTALL = (
    "pip install -r requirements/test.txt && pip install --no-deps --no-build-isolation -e ."
)


def test_readme_gives_one_run_and_one_test_command() -> None:
    readme = (REPO_ROOT / "README.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", readme, re.S)
    assert RUN_COMMANDS in blocks
    assert f"{TEST_INSTALL}\npython -m pytest\n" in blocks
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    assert f"{TEST_INSTALL}\npython -m pytest\n" in ci
    # a new venv with pip's cache off: nothing left on the machine can stand in for the lock
    assert "rm -rf .venv" in ci and "PIP_NO_CACHE_DIR=1" in ci


def _pyproject() -> dict:  # type: ignore[type-arg]
    return tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())


def _locked(name: str) -> dict[str, Version]:
    """``{canonical name: version}`` of a requirements lock; every pin must carry a hash."""
    text = (REPO_ROOT / "requirements" / name).read_text()
    pins: dict[str, Version] = {}
    for block in re.split(r"\n(?=[A-Za-z0-9])", text):
        match = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)", block)
        if match:
            assert "--hash=sha256:" in block, f"{name}: {match.group(1)} has no hash"
            pins[canonicalize_name(match.group(1))] = Version(match.group(2))
    return pins


@pytest.mark.parametrize(
    ("lock", "extras"), [("run.txt", []), ("test.txt", ["test"]), ("dev.txt", ["test", "dev"])]
)
def test_every_dependency_is_locked_within_its_range(lock: str, extras: list[str]) -> None:
    project = _pyproject()["project"]
    wanted = [Requirement(r) for r in project["dependencies"]]
    for extra in extras:
        wanted += [Requirement(r) for r in project["optional-dependencies"][extra]]
    pins = _locked(lock)
    for requirement in wanted:
        name = canonicalize_name(requirement.name)
        if name == canonicalize_name(project["name"]):
            continue  # dev's extra names the project's own [test]
        assert name in pins, f"{lock} does not lock {name}"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{lock} locks {name}=={pins[name]}, outside {requirement.specifier}"
        )
    # the build backend too, for --no-build-isolation
    assert "setuptools" in pins


def test_the_three_locks_agree_on_every_version() -> None:
    dev = _locked("dev.txt")
    for lock in ("run.txt", "test.txt"):
        for name, version in _locked(lock).items():
            assert dev.get(name) == version, (
                f"{lock} has {name}=={version}, dev.txt {dev.get(name)}"
            )


def test_the_store_server_and_the_embedded_store_are_one_oxigraph_release() -> None:
    """docker-compose runs ``oxigraph serve``, ``heritage serve`` pyoxigraph: the same engine
    at the same release answers the same queries alike."""
    pins = _locked("run.txt")
    assert pins["oxigraph"] == pins["pyoxigraph"]


def test_every_api_dependency_has_an_upper_bound() -> None:
    for requirement in map(Requirement, _pyproject()["project"]["dependencies"]):
        assert any(spec.operator == "<" for spec in requirement.specifier), requirement


def test_the_image_installs_the_lock_and_runs_as_an_ordinary_user() -> None:
    dockerfile = (REPO_ROOT / "Dockerfile").read_text()
    lock_install = dockerfile.index("-r requirements/run.txt")
    assert lock_install < dockerfile.index("COPY service")  # the dependency layer comes first
    assert "--no-deps" in dockerfile
    users = re.findall(r"^USER (\S+)", dockerfile, re.M)
    assert users and users[-1] not in {"root", "0"}
    ignored = (REPO_ROOT / ".dockerignore").read_text().split()
    assert {".venv", "data", ".git"} <= set(ignored)
