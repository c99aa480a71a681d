"""What each role may do. Reads need no key for what is public; what else a key may see
is its level's (service.access.levels, docs/access.md)."""

from __future__ import annotations

from enum import StrEnum

from service.keys.models import Role


class Permission(StrEnum):
    write_collection = "write_collection"  # create, modify, delete records and scans
    analyse = "analyse"  # run analyses (saliency, similarity, segmentation...)
    fabricate = "fabricate"  # order fabrication jobs
    manage_keys = "manage_keys"


ROLE_PERMISSIONS: dict[Role, frozenset[Permission]] = {
    Role.curator: frozenset({Permission.write_collection, Permission.analyse}),
    Role.researcher: frozenset({Permission.analyse}),
    Role.fabricator: frozenset({Permission.fabricate}),
    Role.admin: frozenset(Permission),
}


def role_allows(role: str, permission: Permission) -> bool:
    try:
        return permission in ROLE_PERMISSIONS[Role(role)]
    except ValueError:
        return False
