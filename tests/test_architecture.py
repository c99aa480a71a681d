"""The layering rules hold (import-linter), and the contract really catches a violation."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    lint_imports = Path(sys.executable).parent / "lint-imports"
    return subprocess.run(
        [str(lint_imports), "--no-cache"],
        cwd=root,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(root), "PATH": str(Path(sys.executable).parent)},
    )


def test_import_contracts_hold() -> None:
    result = _lint_imports(REPO_ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


def test_contract_fails_when_geometry_imports_the_database(tmp_path: Path) -> None:
    copy = tmp_path / "repo"
    for name in ("service", "workers", "migrations"):
        shutil.copytree(REPO_ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO_ROOT / "pyproject.toml", copy / "pyproject.toml")
    (copy / "workers" / "geometry" / "leak.py").write_text("import sqlalchemy\n")
    result = _lint_imports(copy)
    assert result.returncode != 0
    assert "workers.geometry.leak -> sqlalchemy" in result.stdout
