"""Install the newest releases that pyproject.toml's ranges allow into a scratch venv, run the
suite there, and say which packages moved past the lock and what failed.

Not part of CI's pass or fail: it answers "what breaks when we refresh the lock?" before
anyone does (docs/dependencies.md). Usage::

    python scripts/check_newest_dependencies.py            # the whole suite
    python scripts/check_newest_dependencies.py -- -x tests/workers/geometry/fabrication

Exits 0 when the suite passes on the newest versions, 1 when it fails, 2 when they do not
install.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "test.txt"
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def locked_versions(lock: Path) -> dict[str, str]:
    """``{normalised name: version}`` of every ``name==version`` line of a pip-compile lock."""
    versions = {}
    for line in lock.read_text().splitlines():
        match = _PIN.match(line)
        if match:
            versions[_normalised(match.group(1))] = match.group(2)
    return versions


def _normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def moved(locked: dict[str, str], newest: dict[str, str]) -> list[tuple[str, str, str]]:
    """``(name, locked, newest)`` for every package whose version differs or that is new or
    gone (shown as ``-``), sorted by name."""
    names = sorted(set(locked) | set(newest))
    return [
        (name, locked.get(name, "-"), newest.get(name, "-"))
        for name in names
        if locked.get(name) != newest.get(name)
    ]


def _run(command: list[str], **kwargs: object) -> subprocess.CompletedProcess[str]:
    print("$", " ".join(command), flush=True)
    return subprocess.run(command, text=True, **kwargs)  # type: ignore[call-overload]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--venv", type=Path, help="scratch venv (default: a temporary one)")
    parser.add_argument("pytest_args", nargs="*", help="after --: arguments for pytest")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="heritage-newest-") as scratch:
        venv = args.venv or Path(scratch) / "venv"
        env = dict(os.environ, PIP_NO_CACHE_DIR="1", PIP_DISABLE_PIP_VERSION_CHECK="1")
        _run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
        python = str(venv / "bin" / "python")
        _run([python, "-m", "pip", "install", "--quiet", "--upgrade", "pip"], env=env, check=True)
        # ranges only, no lock: pip takes the newest release each range allows
        install = _run(
            [python, "-m", "pip", "install", "--quiet", "--upgrade", "-e", f"{ROOT}[test]"],
            env=env,
        )
        if install.returncode:
            print("\nThe newest versions the ranges allow do not install (see above).")
            return 2
        freeze = _run(
            [python, "-m", "pip", "list", "--format=freeze", "--exclude-editable"],
            env=env,
            capture_output=True,
            check=True,
        ).stdout
        newest = {
            _normalised(name): version
            for name, _, version in (line.partition("==") for line in freeze.splitlines())
            if version
        }
        # the venv's own tools are not the project's dependencies
        for tool in ("pip", "setuptools", "wheel"):
            newest.pop(tool, None)
        locked = {k: v for k, v in locked_versions(LOCK).items() if k != "setuptools"}

        started = time.monotonic()
        tests = _run(
            [python, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args.pytest_args],
            cwd=ROOT,
            env=env,
            capture_output=True,
        )
        seconds = time.monotonic() - started

    changes = moved(locked, newest)
    print(f"\nPackages the newest install has at another version than {LOCK.relative_to(ROOT)}:")
    if not changes:
        print("  none: the lock is the newest")
    width = max((len(name) for name, _, _ in changes), default=0)
    for name, old, new in changes:
        print(f"  {name:<{width}}  {old:>14} -> {new}")
    failures = [line for line in tests.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    summary = tests.stdout.strip().splitlines()[-1:] or ["(pytest printed nothing)"]
    print(f"\npytest on the newest versions ({seconds:.0f} s): {summary[0]}")
    for line in failures:
        print(" ", line)
    if tests.returncode and not failures:
        print(tests.stdout[-4000:], tests.stderr[-4000:])
    return 0 if tests.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
