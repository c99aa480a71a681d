"""HTTP content negotiation: the offered media type an Accept header prefers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence


def negotiate(
    accept: str | None, offers: Sequence[str], aliases: Mapping[str, str] | None = None
) -> str | None:
    """The offer the ``Accept`` header prefers, or ``None`` when it admits none.

    Each offer takes the q-value of the most specific range that matches it (exact type,
    then an alias of it, then ``type/*``, then ``*/*``); the highest q wins, ties go to the
    earlier offer, q=0 excludes. No header, or an empty one, admits the first offer.
    """
    if accept is None or not accept.strip():
        return offers[0]
    aliases = aliases or {}
    best: dict[str, tuple[int, float]] = {}  # offer -> (specificity, q)
    for item in accept.split(","):
        media_range, *parameters = item.split(";")
        media_range = media_range.strip().lower()
        if "/" not in media_range:
            continue
        quality = 1.0
        for parameter in parameters:
            name, _, value = parameter.partition("=")
            if name.strip().lower() == "q":
                try:
                    quality = min(max(float(value), 0.0), 1.0)
                except ValueError:
                    quality = -1.0  # a malformed element is ignored
        if quality < 0:
            continue
        kind = media_range.partition("/")[0]
        for offer in offers:
            if media_range == offer:
                specificity = 4
            elif aliases.get(media_range) == offer:
                specificity = 3
            elif media_range == f"{kind}/*" and offer.startswith(f"{kind}/"):
                specificity = 2
            elif media_range == "*/*":
                specificity = 1
            else:
                continue
            if specificity > best.get(offer, (0, 0.0))[0]:
                best[offer] = (specificity, quality)
    chosen, chosen_quality = None, 0.0
    for offer in offers:
        quality = best.get(offer, (0, 0.0))[1]
        if quality > chosen_quality:
            chosen, chosen_quality = offer, quality
    return chosen
