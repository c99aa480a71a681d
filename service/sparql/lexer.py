"""The keywords of a SPARQL query, found by tokenising it (SPARQL 1.1 §19.8), not by a
substring search: ``SERVICE`` inside a string, an IRI, a comment, a prefixed name
(``ex:SERVICE``) or a variable (``?service``) is not the keyword.

One linear pass with one regular expression, so a 1 MiB query costs milliseconds and no
parse tree. What the grammar needs to tell a keyword from everything else is lexical: the
keyword ``SERVICE`` can only start a ServiceGraphPattern, so finding it as a token is finding
that pattern.
"""

from __future__ import annotations

import re

__all__ = ["keywords", "nesting_depth", "reaches_out", "unescape_codepoints"]

# Alternatives in the order they must be tried at one position; only the last group (a bare
# word) is a keyword candidate.
_TOKEN = re.compile(
    r"""
      (?:\#[^\n\r]*)                                   # comment
    | (?:'''(?:[^'\\]|\\.|'(?!''))*''')                # long strings
    | (?:\"\"\"(?:[^"\\]|\\.|"(?!""))*\"\"\")
    | (?:'(?:[^'\\\n\r]|\\.)*')                        # short strings
    | (?:"(?:[^"\\\n\r]|\\.)*")
    | (?:<[^<>"{}|^`\\\x00-\x20]*>)                    # IRI reference (not the < operator)
    | (?:[?$][A-Za-z0-9_\u00B7-\uFFFF]+)               # variable
    | (?:[A-Za-z_\u00C0-\uFFFF][\w.\-\u00B7-\uFFFF]*:[^\s(){}\[\],;.]*)  # prefixed name
    | (?::[^\s(){}\[\],;]*)                            # name in the empty prefix
    | (?:_:[^\s(){}\[\],;.]+)                          # blank node label
    | ([A-Za-z][A-Za-z_]*)                             # a bare word: keyword, or a/true/false
    | (?:\S)                                           # anything else, one character at a time
    """,
    re.VERBOSE | re.DOTALL,
)

#: Keywords that make the store reach another server (SPARQL 1.1 Federated Query). ``LOAD``
#: fetches too, but it is an update, refused before this is asked.
REACHING_OUT = frozenset({"SERVICE"})


_CODEPOINT_ESCAPE = re.compile(r"\\u([0-9A-Fa-f]{4})|\\U([0-9A-Fa-f]{8})")


def unescape_codepoints(text: str) -> str:
    """``\\u0053`` -> ``S``: SPARQL applies codepoint escapes to the whole query before it
    parses it (§19.2), so ``\\u0053ERVICE`` is the keyword SERVICE."""

    def char(match: re.Match[str]) -> str:
        code = int(match.group(1) or match.group(2), 16)
        return chr(code) if code <= 0x10FFFF else match.group()

    return _CODEPOINT_ESCAPE.sub(char, text)


def keywords(text: str) -> list[str]:
    """The bare words of ``text`` outside strings, IRIs, comments, names and variables,
    upper-cased, in order (after codepoint escapes are applied)."""
    text = unescape_codepoints(text)
    return [match.group(1).upper() for match in _TOKEN.finditer(text) if match.group(1)]


_OPENING, _CLOSING = frozenset("{(["), frozenset("})]")


def nesting_depth(text: str) -> int:
    """The deepest nesting of ``{ ( [`` in ``text`` outside strings, IRIs and comments (a
    parser recurses once per level: the store's would overflow its stack on a deep one)."""
    depth = deepest = 0
    for match in _TOKEN.finditer(unescape_codepoints(text)):
        token = match.group()
        if token in _OPENING:
            depth += 1
            deepest = max(deepest, depth)
        elif token in _CLOSING:
            depth = max(depth - 1, 0)
    return deepest


def reaches_out(text: str) -> str | None:
    """The first keyword of ``text`` that would make the store contact another server, or
    ``None``."""
    for word in keywords(text):
        if word in REACHING_OUT:
            return word
    return None
