"""Copy the pages' front-end packages from the npm registry into the repository.

    python scripts/refresh_web_assets.py            the versions service/web/vendor.json names
    python scripts/refresh_web_assets.py --upgrade  the newest release of each, recorded there

Each package is fetched with `npm pack` (the registry's tarball, checked against its
integrity hash by npm) and only the files the manifest lists are copied. The manifest keeps
each package's version and licence; docs/web.md lists them for people.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tarfile
import tempfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
MANIFEST = REPO_ROOT / "service/web/vendor.json"


def _npm(*args: str, cwd: Path) -> str:
    done = subprocess.run(["npm", *args], cwd=cwd, check=True, capture_output=True, text=True)
    return done.stdout.strip()


def refresh(package: dict[str, object], *, upgrade: bool, work: Path) -> None:
    name = str(package["name"])
    if upgrade:
        package["version"] = _npm("view", name, "version", cwd=work)
        package["licence"] = _npm("view", f"{name}@{package['version']}", "license", cwd=work)
    tarball = work / _npm("pack", "--silent", f"{name}@{package['version']}", cwd=work)
    unpacked = work / tarball.stem
    with tarfile.open(tarball) as archive:
        archive.extractall(unpacked, filter="data")
    dest = REPO_ROOT / str(package["dest"])
    shutil.rmtree(dest, ignore_errors=True)  # a file the manifest no longer lists goes too
    files: dict[str, str] = package["files"]  # type: ignore[assignment]
    for source, target in files.items():
        (dest / target).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(unpacked / "package" / source, dest / target)
    print(f"{name}@{package['version']} ({package['licence']}): {len(files)} files -> {dest}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--upgrade", action="store_true", help="take the newest releases")
    args = parser.parse_args()
    manifest = json.loads(MANIFEST.read_text())
    with tempfile.TemporaryDirectory() as work:
        for package in manifest["packages"]:
            refresh(package, upgrade=args.upgrade, work=Path(work))
    MANIFEST.write_text(json.dumps(manifest, indent=2) + "\n")


if __name__ == "__main__":
    main()
