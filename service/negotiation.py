"""HTTP content negotiation: pick the best offered media type for an Accept header."""

from __future__ import annotations

from typing import NamedTuple


class MediaRange(NamedTuple):
    type: str
    subtype: str
    q: float
    specificity: int  # */* < type/* < type/subtype, for tie-breaking


def parse_accept(header: str | None) -> list[MediaRange]:
    """The media ranges of an Accept header; a missing or empty header accepts anything."""
    if not header or not header.strip():
        return [MediaRange("*", "*", 1.0, 0)]
    ranges = []
    for part in header.split(","):
        media, *params = (p.strip() for p in part.split(";"))
        if "/" not in media:
            continue
        type_, subtype = (s.strip().lower() for s in media.split("/", 1))
        q = 1.0
        for param in params:
            name, _, value = param.partition("=")
            if name.strip().lower() == "q":
                try:
                    q = min(max(float(value), 0.0), 1.0)
                except ValueError:
                    q = 0.0
        specificity = 0 if type_ == "*" else (1 if subtype == "*" else 2)
        ranges.append(MediaRange(type_, subtype, q, specificity))
    return ranges


def _quality(offer: str, ranges: list[MediaRange]) -> float:
    """q of the most specific range that matches ``offer`` (RFC 9110 §12.5.1)."""
    type_, subtype = offer.lower().split("/", 1)
    best: MediaRange | None = None
    for r in ranges:
        if (
            (r.type in ("*", type_))
            and (r.subtype in ("*", subtype))
            and (best is None or r.specificity > best.specificity)
        ):
            best = r
    return best.q if best else 0.0


def choose(header: str | None, offers: list[str]) -> str | None:
    """The offer with the highest q (ties: the earlier offer, i.e. the server's preference);
    None when nothing offered is acceptable (answer 406)."""
    ranges = parse_accept(header)
    scored = [(_quality(offer, ranges), -i, offer) for i, offer in enumerate(offers)]
    q, _, offer = max(scored)
    return offer if q > 0 else None
