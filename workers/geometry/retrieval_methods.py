"""The registry of retrieval descriptors and ranking methods: the one place a similarity
method is added.

* A :class:`Descriptor` is a vector every analysis computes from the analysed mesh and stores
  under its ``key`` (``analysis.json``'s ``descriptors`` map, the ``scan_features.descriptors``
  JSON map, a search's features): a new descriptor needs no new column and no migration.
* A :class:`RankingMethod` is what ``GET /scans/{id}/similar?method=…`` accepts: the
  descriptor it compares and its distance. A method that ``reranks`` keeps only a prefilter
  by that distance and hands the candidates to a re-ranker (SIFT flow on the best views).

The analysis (``workers.geometry.analysis``), the service's ranking and storage, the API's
``method`` parameter and the bench's retrieval methods all read these two maps, so adding a
method is one module with its functions and one :func:`register_descriptor` /
:func:`register_method` call (``docs/architecture.md``, "where to change what").
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from workers.geometry.calibration import APPEARANCE_PATTERNS, LogisticCalibration
from workers.geometry.descriptors import d2_descriptor, saliency_histogram
from workers.geometry.registry import Registry
from workers.geometry.retrieval import emd_distances, l1_distances, view_vector
from workers.geometry.strip_descriptor import (
    APPEARANCE_NOVELTY,
    appearance_distances,
    appearance_strip_distances,
    strip_sift,
)

__all__ = [
    "DEFAULT_METHOD",
    "DESCRIPTORS",
    "METHODS",
    "AnalysedMesh",
    "Descriptor",
    "RankingMethod",
    "compute_descriptors",
    "register_descriptor",
    "register_method",
    "registered",
]


class AnalysedMesh(NamedTuple):
    """What a descriptor may look at: the analysis's arrays of one scan.

    vertices : (n, 3) float64 and faces : (m, 3) int64, the scan as uploaded;
    saliency : (n,) float64 per vertex; best_view : (s, s) uint8 grayscale image, the scan
    rendered from its best viewpoint (as :func:`workers.geometry.views.render_best_view`
    returns it).

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1-5.2: the saliency map and the best 2D view as descriptors.
    """

    vertices: np.ndarray
    faces: np.ndarray
    saliency: np.ndarray
    best_view: np.ndarray


@dataclass(frozen=True)
class Descriptor:
    """A stored vector: ``compute`` maps the analysed mesh to a (b,) float array.

    ``key`` names it in the stored descriptor maps; ``summary`` says what it is.

    References
    ----------
    .. [1] None (bookkeeping, no paper); the registry pattern of ``bench/eval/methods.py``
       and :class:`workers.geometry.registry.Registry`.
    """

    key: str
    compute: Callable[[AnalysedMesh], np.ndarray]
    summary: str


#: Distances from one (b,) query to each row of an (n, b) collection -> (n,) float64.
Distances = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class RankingMethod:
    """A ``method`` of the similarity API: rank by ``distance`` between stored
    ``descriptor`` vectors; with ``reranks``, keep the prefilter's nearest for the
    re-ranker.

    References
    ----------
    .. [1] None (bookkeeping, no paper); the registry pattern of ``bench/eval/methods.py``
       and :class:`workers.geometry.registry.Registry`.
    """

    name: str
    descriptor: str
    distance: Distances
    summary: str
    reranks: bool = False
    #: A query farther than this from every labelled scan gets no pattern, motif or style
    #: suggestion: nothing in the collection looks like it (``None``: no such bound).
    novelty_distance: float | None = None
    #: Changes when the method ranks differently (kept with each suggestion it makes).
    version: str = "1"
    #: Ranks along axes learned from the collection's curated patterns
    #: (:mod:`workers.geometry.learned_metric`); ``distance`` is its fallback while fewer
    #: than two patterns have two labelled scans each.
    learns: bool = False
    #: Per facet (``patterns``, ``motifs``, ``style``), the map that turns its neighbours'
    #: vote into a calibrated confidence (:mod:`workers.geometry.calibration`); a facet
    #: without one is suggested at its raw vote share.
    calibrations: Mapping[str, LogisticCalibration] = field(default_factory=dict)


DESCRIPTORS: Registry[Descriptor] = Registry("descriptor")
METHODS: Registry[RankingMethod] = Registry("ranking method")


def register_descriptor(descriptor: Descriptor) -> Descriptor:
    """Add a descriptor to :data:`DESCRIPTORS` under its ``key``.

    Parameters
    ----------
    descriptor : Descriptor

    Returns
    -------
    Descriptor
        ``descriptor`` itself.

    Raises
    ------
    ValueError
        If another, unequal descriptor is registered under the same key (registering the
        same one again is a no-op).

    References
    ----------
    .. [1] None (bookkeeping, no paper); the registry pattern of ``bench/eval/methods.py``
       and :class:`workers.geometry.registry.Registry`.
    """
    return DESCRIPTORS.add(descriptor.key, descriptor)


def register_method(method: RankingMethod) -> RankingMethod:
    """Add a ranking method to :data:`METHODS` under its ``name``.

    Parameters
    ----------
    method : RankingMethod
        Its ``descriptor`` must already be registered.

    Returns
    -------
    RankingMethod
        ``method`` itself.

    Raises
    ------
    ValueError
        If its descriptor is not registered, or another, unequal method is registered
        under the same name (registering the same one again is a no-op).

    References
    ----------
    .. [1] None (bookkeeping, no paper); the registry pattern of ``bench/eval/methods.py``
       and :class:`workers.geometry.registry.Registry`.
    """
    if method.descriptor not in DESCRIPTORS:
        raise ValueError(
            f"method {method.name!r} needs an unknown descriptor {method.descriptor!r}"
        )
    return METHODS.add(method.name, method)


@contextmanager
def registered(descriptor: Descriptor, method: RankingMethod) -> Iterator[RankingMethod]:
    """Register a descriptor and its method for the duration of a block (tests, experiments).

    Parameters
    ----------
    descriptor : Descriptor
    method : RankingMethod
        Normally comparing ``descriptor``; it may name any registered descriptor.

    Returns
    -------
    contextmanager of RankingMethod
        Yields ``method`` once both are registered; on leaving the block both names are
        removed from the registries (also if they were registered before it).

    Raises
    ------
    ValueError
        As :func:`register_descriptor` and :func:`register_method`.

    References
    ----------
    .. [1] None (bookkeeping, no paper); the registry pattern of ``bench/eval/methods.py``
       and :class:`workers.geometry.registry.Registry`.
    """
    register_descriptor(descriptor)
    try:
        yield register_method(method)
    finally:
        METHODS.pop(method.name, None)
        DESCRIPTORS.pop(descriptor.key, None)


def compute_descriptors(mesh: AnalysedMesh) -> dict[str, list[float]]:
    """Every registered descriptor of one analysed mesh, JSON-ready, in registry order.

    Parameters
    ----------
    mesh : AnalysedMesh

    Returns
    -------
    dict of str to list of float
        Descriptor ``key`` -> its vector as a list of Python floats.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2 and §6: the descriptors compared (best view, saliency
       histogram, D2); see each descriptor's function for its source.
    """
    return {
        key: np.asarray(d.compute(mesh), dtype=np.float64).tolist()
        for key, d in DESCRIPTORS.items()
    }


register_descriptor(
    Descriptor(
        "d2",
        lambda mesh: d2_descriptor(mesh.vertices, mesh.faces),
        "the D2 shape distribution (Osada et al. 2002)",
    )
)
register_descriptor(
    Descriptor(
        "saliency_histogram",
        lambda mesh: saliency_histogram(mesh.vertices, mesh.faces, mesh.saliency),
        "the area-weighted histogram of mesh saliency",
    )
)
register_descriptor(
    Descriptor(
        "view_vector",
        lambda mesh: view_vector(mesh.best_view),
        "the best view shrunk to 16 x 16, unit length (SIFT flow's prefilter until issue 17)",
    )
)
register_descriptor(
    Descriptor(
        "appearance",
        lambda mesh: np.concatenate(
            [
                strip_sift(mesh.best_view),
                saliency_histogram(mesh.vertices, mesh.faces, mesh.saliency),
            ]
        ),
        "dense SIFT of the normalised best view pooled over four bands across the moulding "
        "(strip-sift), followed by the saliency histogram",
    )
)
#: The method ``/similar`` and ``/searches`` rank by unless asked otherwise.
DEFAULT_METHOD = "learned"
#: The method whose neighbours vote on an upload's pattern, motifs and style. Not the
#: learned metric: its votes are near-unanimous even when wrong (93 % right among the 98 %
#: it would suggest at 0.6, against appearance's 97.5 % of 73 %; docs/retrieval.md).
ENRICHMENT_METHOD = "appearance"
register_method(
    RankingMethod(
        "learned",
        "appearance",
        appearance_distances,
        "appearance's vector along the axes that best separate the collection's curated "
        "patterns (shrinkage discriminant analysis; appearance until two patterns have two "
        "labelled scans each)",
        learns=True,
    )
)
register_method(
    RankingMethod(
        "appearance",
        "appearance",
        appearance_distances,
        "strip-sift and the saliency histogram together (the enrichment's vote)",
        novelty_distance=APPEARANCE_NOVELTY,
        calibrations={"patterns": APPEARANCE_PATTERNS},
    )
)
register_method(
    RankingMethod(
        "strip-sift",
        "appearance",
        appearance_strip_distances,
        "dense SIFT of the normalised best view pooled across the moulding, Euclidean, either "
        "way up",
    )
)
register_method(RankingMethod("d2", "d2", l1_distances, "the D2 shape distribution, L1"))
register_method(
    RankingMethod(
        "saliency-histogram",
        "saliency_histogram",
        emd_distances,
        "the saliency histogram, 1-D earth mover's distance",
    )
)
register_method(
    RankingMethod(
        "siftflow",
        "appearance",
        appearance_distances,
        "the best views aligned by SIFT flow (alignment energy per pixel; seed 001's method) "
        "after an appearance prefilter",
        reranks=True,
        version="2",  # issue 17: the reference's multigrid and windows, 2 iterations a level
    )
)
