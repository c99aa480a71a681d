"""Who may see what: visibility levels, the viewer of a session, and the one query filter
every repository's reads pass through (docs/access.md)."""
