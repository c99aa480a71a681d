"""The scaled-out deployment files describe something that can run: every service has a
healthcheck or is a one-off, and every command is a real `heritage` sub-command."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from service.cli import build_parser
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


def test_readme_gives_one_run_and_one_test_command() -> None:
    readme = (REPO_ROOT / "README.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", readme, re.S)
    assert "pip install . && heritage serve\n" in blocks
    assert "pip install -e '.[test]' && python -m pytest\n" in blocks
    assert "pip install -e '.[test]' && python -m pytest" in (REPO_ROOT / ".ci" / "run").read_text()
