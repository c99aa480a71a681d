"""The methods scored by the harness: a registry, the baselines, and the runs that score them.

A method belongs to one task:

* **retrieval**: either maps an :class:`~bench.eval.dataset.Item` to a 1-d descriptor
  (compared with a registered ``metric``), or, with ``matrix=True``, maps the list of items
  to a full ``(n, n)`` distance matrix;
* **period**: maps an item to its motif period in mm (NaN, or raising, is a failure);
* **enhancement**: maps a painted item to new vertices ``(n, 3)`` (same order and faces),
  its estimate of the scan without paint.

Other modules add methods with the :func:`register` decorator::

    from bench.eval.methods import register

    @register("retrieval", "d2", metric="chi2")
    def d2(item):
        return histogram_of_distances(item.vertices)

and ``python -m bench.eval retrieval --method package.module:d2`` imports and runs it (a
plain function works too: a descriptor method for retrieval, unless it has an attribute
``matrix = True``).
"""

from __future__ import annotations

import hashlib
import importlib
import io
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.eval.dataset import Dataset, Item
from bench.eval.metrics import (
    enhancement_distance,
    enhancement_gain,
    period_errors,
    retrieval_scores,
)
from workers.geometry.periodicity import axial_period

__all__ = [
    "DESCRIPTOR_METRICS",
    "REGISTRY",
    "TASKS",
    "Method",
    "descriptor_distances",
    "evaluate",
    "get_method",
    "principal_axes",
    "register",
]

TASKS: tuple[str, ...] = ("retrieval", "period", "enhancement")


# --------------------------------------------------------------------------- registry


@dataclass(frozen=True)
class Method:
    """A registered method.

    Attributes
    ----------
    task : str
        One of :data:`TASKS`.
    name : str
        What ``--method`` calls it.
    function : callable
        ``item -> descriptor``, ``items -> distances`` (``matrix``), ``item -> float`` or
        ``item -> vertices``, as the task requires.
    matrix : bool
        Retrieval only: ``function`` gives the whole distance matrix.
    metric : str or callable
        Retrieval descriptors only: a name in :data:`DESCRIPTOR_METRICS`, or
        ``(descriptors (n, d)) -> (n, n)``.
    description : str
        One line for listings; defaults to the first line of the docstring.
    """

    task: str
    name: str
    function: Callable[..., Any]
    matrix: bool = False
    metric: str | Callable[[np.ndarray], np.ndarray] = "euclidean"
    description: str = ""


#: ``REGISTRY[task][name]``: every method known without ``module:function``.
REGISTRY: dict[str, dict[str, Method]] = {task: {} for task in TASKS}


def _first_line(function: Callable[..., Any]) -> str:
    doc = (function.__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


def _checked_task(task: str) -> str:
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; use one of {TASKS}")
    return task


def register(
    task: str,
    name: str | None = None,
    *,
    matrix: bool = False,
    metric: str | Callable[[np.ndarray], np.ndarray] = "euclidean",
    description: str | None = None,
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator adding a function to :data:`REGISTRY` (the function is returned unchanged).

    Parameters
    ----------
    task : str
        One of :data:`TASKS`.
    name : str, optional
        The method's name; defaults to the function's name with ``_`` as ``-``.
    matrix, metric, description
        As the :class:`Method` attributes.

    Raises
    ------
    ValueError
        For an unknown task or metric, ``matrix`` outside retrieval, or a name already
        registered for the task by another function.
    """
    _checked_task(task)
    if matrix and task != "retrieval":
        raise ValueError("only retrieval methods can give a distance matrix")
    if isinstance(metric, str) and metric not in DESCRIPTOR_METRICS:
        raise ValueError(f"unknown metric {metric!r}; use one of {sorted(DESCRIPTOR_METRICS)}")

    def decorate(function: Callable[..., Any]) -> Callable[..., Any]:
        method_name = name or function.__name__.strip("_").replace("_", "-")
        existing = REGISTRY[task].get(method_name)
        if existing is not None and existing.function is not function:
            same = (existing.function.__module__, existing.function.__qualname__) == (
                function.__module__,
                function.__qualname__,
            )
            if not same:  # a module imported twice re-registers itself; anything else is a clash
                raise ValueError(f"a {task} method called {method_name!r} is already registered")
        method = Method(
            task, method_name, function, matrix, metric, description or _first_line(function)
        )
        REGISTRY[task][method_name] = method
        tagged = dict(getattr(function, "__bench_methods__", {}))
        tagged[task] = method
        function.__bench_methods__ = tagged  # type: ignore[attr-defined]
        return function

    return decorate


def get_method(task: str, name: str) -> Method:
    """The method called ``name`` for ``task``: a registered name or ``module:function``.

    Raises
    ------
    ValueError
        If the task or name is unknown, or ``module:function`` does not name a callable.
    """
    _checked_task(task)
    if ":" not in name:
        try:
            return REGISTRY[task][name]
        except KeyError:
            known = ", ".join(sorted(REGISTRY[task])) or "none"
            raise ValueError(
                f"no {task} method called {name!r} (registered: {known}; or give module:function)"
            ) from None
    module_name, _, attribute = name.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"cannot import {module_name!r} for method {name!r}: {exc}") from exc
    function = getattr(module, attribute, None)
    if function is None or not callable(function):
        raise ValueError(f"{module_name} has no callable {attribute!r}")
    tagged = getattr(function, "__bench_methods__", {})
    if task in tagged:
        return tagged[task]
    return Method(
        task,
        name,
        function,
        matrix=bool(getattr(function, "matrix", False)) and task == "retrieval",
        metric=getattr(function, "metric", "euclidean"),
        description=_first_line(function),
    )


# --------------------------------------------------------------------------- descriptors


def _euclidean(x: np.ndarray) -> np.ndarray:
    squared = (x**2).sum(axis=1)
    d2 = squared[:, None] + squared[None, :] - 2.0 * x @ x.T
    return np.sqrt(np.maximum(d2, 0.0))


def _l1(x: np.ndarray) -> np.ndarray:
    return np.abs(x[:, None, :] - x[None, :, :]).sum(axis=2)


def _chi2(x: np.ndarray) -> np.ndarray:
    if (x < 0).any():
        raise ValueError("the chi2 metric needs non-negative descriptors (histograms)")
    total = x[:, None, :] + x[None, :, :]
    diff = (x[:, None, :] - x[None, :, :]) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        return 0.5 * np.where(total > 0, diff / total, 0.0).sum(axis=2)


def _cosine(x: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(x, axis=1)
    if (norms == 0).any():
        raise ValueError("the cosine metric needs non-zero descriptors")
    unit = x / norms[:, None]
    return np.clip(1.0 - unit @ unit.T, 0.0, 2.0)


#: Named distances between descriptors: ``(n, d) -> (n, n)``.
DESCRIPTOR_METRICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "euclidean": _euclidean,
    "l1": _l1,
    "chi2": _chi2,
    "cosine": _cosine,
}


def descriptor_distances(
    descriptors: Sequence[np.ndarray] | np.ndarray,
    metric: str | Callable[[np.ndarray], np.ndarray] = "euclidean",
) -> np.ndarray:
    """All pairwise distances between descriptors.

    Parameters
    ----------
    descriptors : sequence of numpy.ndarray or numpy.ndarray
        ``n`` one-dimensional descriptors of one length ``d``, or an ``(n, d)`` array.
    metric : str or callable
        A name in :data:`DESCRIPTOR_METRICS` or ``(n, d) -> (n, n)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, n)`` float64.

    Raises
    ------
    ValueError
        If descriptors differ in length, are not finite, or the metric is unknown.
    """
    rows = [np.asarray(x, dtype=np.float64) for x in descriptors]
    if not rows:
        raise ValueError("no descriptors")
    if any(r.ndim != 1 for r in rows) or len({r.shape for r in rows}) != 1:
        raise ValueError("descriptors must be 1-d arrays of one length")
    x = np.stack(rows)
    if not np.isfinite(x).all():
        bad = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise ValueError(f"descriptor {bad} holds NaN or infinite values")
    if isinstance(metric, str):
        if metric not in DESCRIPTOR_METRICS:
            raise ValueError(f"unknown metric {metric!r}; use one of {sorted(DESCRIPTOR_METRICS)}")
        metric = DESCRIPTOR_METRICS[metric]
    return np.asarray(metric(x), dtype=np.float64)


def principal_axes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and principal axes of a point set.

    Parameters
    ----------
    vertices : numpy.ndarray
        Shape ``(n, 3)``, ``n >= 1``.

    Returns
    -------
    centroid : numpy.ndarray
        Shape ``(3,)``.
    axes : numpy.ndarray
        Shape ``(3, 3)``, orthonormal rows by decreasing variance; each row's sign is fixed
        so that its largest component is positive (a reproducible choice, not a meaningful one).
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] == 0:
        raise ValueError(f"vertices must have shape (n, 3) with n >= 1, not {v.shape}")
    centroid = v.mean(axis=0)
    centred = v - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes = vectors[:, ::-1].T.copy()
    signs = np.sign(axes[np.arange(3), np.abs(axes).argmax(axis=1)])
    return centroid, axes * signs[:, None]


# --------------------------------------------------------------------------- baselines


@register("retrieval", "random", matrix=True)
def random_distances(items: Sequence[Item], seed: int = 0) -> np.ndarray:
    """Chance level: symmetric random distances from a fixed seed."""
    rng = np.random.default_rng(seed)
    d = rng.random((len(items), len(items)))
    return (d + d.T) / 2.0


@register("retrieval", "extent")
def extent_descriptor(item: Item) -> np.ndarray:
    """Sorted bounding-box extents along the principal axes, over the largest (crude shape)."""
    centroid, axes = principal_axes(item.vertices)
    projected = (item.vertices - centroid) @ axes.T
    extents = np.sort(np.ptp(projected, axis=0))[::-1]
    return extents / extents[0]


def _axis_of(item: Item, true_axis: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(origin, direction, up): the ground truth's, or the PCA main axis (up left to guess)."""
    if true_axis:
        axis = item.truth["axis"]
        return (
            np.asarray(axis["origin"], dtype=np.float64),
            np.asarray(axis["direction"], dtype=np.float64),
            np.asarray(item.truth["up"], dtype=np.float64),
        )
    centroid, axes = principal_axes(item.vertices)
    return centroid, axes[0], None


@register("period", "autocorrelation")
def autocorrelation_period(item: Item) -> float:
    """axial_period (workers.geometry.periodicity) along the PCA main axis."""
    return float(axial_period(item.vertices, *_axis_of(item, true_axis=False)))


@register("period", "autocorrelation-true-axis")
def autocorrelation_true_axis_period(item: Item) -> float:
    """axial_period along the true axis and up: the estimator without axis finding."""
    return float(axial_period(item.vertices, *_axis_of(item, true_axis=True)))


@register("enhancement", "identity")
def identity_enhancement(item: Item) -> np.ndarray:
    """Return the painted input unchanged: the floor any paint removal must beat."""
    return item.vertices.copy()


# --------------------------------------------------------------------------- running


def _group_rows(
    items: Sequence[Item],
    score: Callable[[list[int]], dict[str, Any]],
    key: Callable[[Item], str] = lambda item: item.pattern,
) -> dict[str, dict[str, Any]]:
    """``score`` of the indices of each group of items (by class unless ``key`` says else)."""
    groups: dict[str, list[int]] = {}
    for index, item in enumerate(items):
        groups.setdefault(key(item), []).append(index)
    return {name: score(indices) for name, indices in sorted(groups.items())}


def _evaluate_retrieval(method: Method, items: list[Item]) -> dict[str, Any]:
    tick = time.perf_counter()
    if method.matrix:
        distances = np.asarray(method.function(items), dtype=np.float64)
    else:
        distances = descriptor_distances([method.function(item) for item in items], method.metric)
    seconds = time.perf_counter() - tick
    if distances.shape != (len(items), len(items)):
        raise ValueError(
            f"method {method.name!r} gave a {distances.shape} matrix for {len(items)} items"
        )
    scores = retrieval_scores(distances, [item.pattern for item in items])
    return {
        "items": len(items),
        "per_class": scores["per_class"],
        "overall": scores["overall"],
        "macro": scores["macro"],
        "excluded": scores["excluded"],
        "timing": {"method_s": seconds, "per_item_ms": 1000 * seconds / len(items)},
    }


def _evaluate_period(method: Method, items: list[Item]) -> dict[str, Any]:
    # plain mouldings have no motif, hence no period to find (their truth says None)
    items = [item for item in items if item.truth.get("period_mm") is not None]
    if not items:
        raise ValueError("the dataset holds no patterned items to estimate a period of")
    predicted = np.full(len(items), np.nan)
    truth = np.array([float(item.truth["period_mm"]) for item in items])
    per_item = []
    seconds = []
    for index, item in enumerate(items):
        tick = time.perf_counter()
        error = None
        try:
            predicted[index] = float(method.function(item))
        except Exception as exc:  # a method that fails on one scan fails that item only
            error = f"{type(exc).__name__}: {exc}"
        seconds.append(time.perf_counter() - tick)
        per_item.append(
            {
                "name": item.name,
                "pattern": item.pattern,
                "kind": item.kind,
                "truth_mm": truth[index],
                "predicted_mm": None if np.isnan(predicted[index]) else predicted[index],
                "error": error,
            }
        )

    def score(indices: list[int]) -> dict[str, Any]:
        return period_errors(predicted[indices], truth[indices])

    return {
        "items": len(items),
        "per_class": _group_rows(items, score),
        "per_kind": _group_rows(items, score, key=lambda item: item.kind),
        "overall": period_errors(predicted, truth),
        "per_item": per_item,
        "timing": {"method_s": float(sum(seconds)), "per_item_ms": 1000 * float(np.mean(seconds))},
    }


def _evaluate_enhancement(method: Method, items: list[Item]) -> dict[str, Any]:
    items = [item for item in items if item.unpainted_vertices is not None]
    if not items:
        raise ValueError("the dataset holds no painted items to remove paint from")
    per_item = []
    seconds = []
    for item in items:
        tick = time.perf_counter()
        enhanced = np.asarray(method.function(item), dtype=np.float64)
        seconds.append(time.perf_counter() - tick)
        truth = item.unpainted_vertices
        assert truth is not None
        per_item.append(
            {
                "name": item.name,
                "pattern": item.pattern,
                "kind": item.kind,
                "paint_layers": item.spec["paint_layers"],
                "input": enhancement_distance(item.vertices, truth, item.faces),
                "enhanced": enhancement_distance(enhanced, truth, item.faces),
                "gain": enhancement_gain(item.vertices, enhanced, truth, item.faces),
            }
        )

    def summary(indices: list[int]) -> dict[str, Any]:
        rows = [per_item[i] for i in indices]
        gains = np.array([row["gain"] for row in rows])
        return {
            "items": len(rows),
            "input_rms_mm": float(np.mean([row["input"]["rms_mm"] for row in rows])),
            "rms_mm": float(np.mean([row["enhanced"]["rms_mm"] for row in rows])),
            "mean_mm": float(np.mean([row["enhanced"]["mean_mm"] for row in rows])),
            "p95_mm": float(np.mean([row["enhanced"]["p95_mm"] for row in rows])),
            "rms_rel": float(np.mean([row["enhanced"]["rms_rel"] for row in rows])),
            "gain_median": float(np.nanmedian(gains)) if np.isfinite(gains).any() else float("nan"),
            "gain_min": float(np.nanmin(gains)) if not np.isnan(gains).all() else float("nan"),
        }

    return {
        "items": len(items),
        "per_class": _group_rows(items, summary),
        "per_kind": _group_rows(items, summary, key=lambda item: item.kind),
        "overall": summary(list(range(len(items)))),
        "per_item": per_item,
        "timing": {"method_s": float(sum(seconds)), "per_item_ms": 1000 * float(np.mean(seconds))},
    }


_EVALUATORS = {
    "retrieval": _evaluate_retrieval,
    "period": _evaluate_period,
    "enhancement": _evaluate_enhancement,
}


def evaluate(task: str, method: Method | str, dataset: Dataset) -> dict[str, Any]:
    """Run a method over a dataset and score it.

    Parameters
    ----------
    task : str
        One of :data:`TASKS`. Period uses the patterned items (not ``plain``), enhancement
        the painted ones, retrieval all of them.
    method : Method or str
        A :class:`Method` or a name for :func:`get_method`.
    dataset : Dataset
        From :func:`bench.eval.dataset.load_dataset`.

    Returns
    -------
    dict
        JSON-ready: ``task``, ``method``, ``description``, ``dataset`` (seed, size, ...),
        ``items`` (how many were scored), ``per_class``, ``overall``, ``timing`` and,
        depending on the task, ``macro``, ``excluded`` or ``per_item``.
    """
    _checked_task(task)
    if isinstance(method, str):
        method = get_method(task, method)
    if method.task != task:
        raise ValueError(f"{method.name!r} is a {method.task} method, not a {task} method")
    result = _EVALUATORS[task](method, dataset.items)
    return {
        "task": task,
        "method": method.name,
        "description": method.description,
        "dataset": dataset.summary(),
        **result,
    }


# --------------------------------------------------------------------------- analysis methods
#
# D2, the saliency histogram and SIFT flow on the best view all come from one run of
# ``workers.geometry.analysis.analyse_mesh`` per scan (1-2 s at 20 000 vertices). Its
# results are cached under the dataset directory, ``<data>/analysis/<name>.npz``, keyed by
# the generator fingerprint, the item's spec and the analysis settings, so re-runs only
# load them. SIFT flow distances are cached too (``<data>/analysis/siftflow-*.npz``).

#: Settings passed to ``analyse_mesh`` (its defaults); part of the cache key.
ANALYSIS_SETTINGS: dict[str, int] = {"target_faces": 100_000, "viewpoints": 300, "view_size": 256}
#: Side the 256 x 256 best views are downsampled to before SIFT flow (Pillow, Lanczos):
#: about 0.07 s a pair instead of 0.3 s.
SIFTFLOW_SIZE = 128
#: Re-ranking mode: how many prefilter neighbours SIFT flow re-ranks, and the side of the
#: thumbnails whose L2 distance is the prefilter.
SIFTFLOW_RERANK = 16
PREFILTER_SIZE = 32
_ANALYSIS_VERSION = 1


@dataclass(frozen=True)
class ItemAnalysis:
    """What the retrieval methods need of one scan's analysis.

    ``best_view`` is the ``view_size`` square grayscale best view (uint8, black background).
    """

    descriptors: dict[str, np.ndarray]  # the ranked descriptors, by registry key
    best_view: np.ndarray
    flat_boundary_fraction: float
    seconds: float
    cached: bool

    @property
    def d2(self) -> np.ndarray:
        return self.descriptors["d2"]

    @property
    def saliency_histogram(self) -> np.ndarray:
        return self.descriptors["saliency_histogram"]


def _ranked_descriptors() -> list[str]:
    """Registry keys of the descriptors the product ranks by directly (not re-ranking)."""
    from workers.geometry.retrieval_methods import METHODS

    return list(dict.fromkeys(m.descriptor for m in METHODS.values() if not m.reranks))


_FINGERPRINT: list[str] = []
_MEMORY: dict[tuple[str, str], ItemAnalysis] = {}
_MANIFESTS: dict[tuple[str, int], dict[str, str]] = {}


def _fingerprint() -> str:
    if not _FINGERPRINT:
        from bench.eval.dataset import generator_fingerprint

        _FINGERPRINT.append(generator_fingerprint())
    return _FINGERPRINT[0]


def _item_generator(item: Item) -> str:
    """The generator that made the item's mesh, as its manifest entry records it (the
    current fingerprint if the directory has no manifest): the mesh on disk, not the code
    now checked out, is what was analysed."""
    from bench.eval.dataset import MANIFEST

    path = _data_dir(item) / MANIFEST
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        return _fingerprint()
    generators = _MANIFESTS.get((str(path), stamp))
    if generators is None:
        try:
            entries = json.loads(path.read_text()).get("items", [])
            generators = {e["name"]: str(e.get("generator")) for e in entries}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            generators = {}
        _MANIFESTS[(str(path), stamp)] = generators
    return generators.get(item.name) or _fingerprint()


def _data_dir(item: Item) -> Path:
    mesh = item.files.get("mesh")
    if mesh is None:
        raise ValueError(f"item {item.name!r} has no mesh file to place its analysis cache by")
    return Path(mesh).parent


def _analysis_key(item: Item) -> str:
    spec = json.dumps(item.spec, sort_keys=True).encode()
    settings = json.dumps(ANALYSIS_SETTINGS, sort_keys=True)
    return (
        f"{_item_generator(item)}|{hashlib.sha256(spec).hexdigest()[:16]}|{settings}"
        f"|v{_ANALYSIS_VERSION}"
    )


def _decode_png(data: bytes) -> np.ndarray:
    from PIL import Image

    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("L"), dtype=np.uint8).copy()


def item_analysis(item: Item, *, cache: bool = True) -> ItemAnalysis:
    """The item's descriptors and best view: from ``<data>/analysis/<name>.npz`` when it
    was made from the same spec by the same generator with the same settings, else from
    ``analyse_mesh`` (and then cached)."""
    key = _analysis_key(item)
    memo = _MEMORY.get((item.name, key))
    if memo is not None:
        return memo
    path = _data_dir(item) / "analysis" / f"{item.name}.npz"
    if cache and path.is_file():
        try:
            with np.load(path, allow_pickle=False) as stored:
                if str(stored["key"]) == key:
                    result = ItemAnalysis(
                        descriptors={k: stored[k] for k in _ranked_descriptors()},
                        best_view=_decode_png(stored["best_view_png"].tobytes()),
                        flat_boundary_fraction=float(stored["flat_boundary_fraction"]),
                        seconds=float(stored["seconds"]),
                        cached=True,
                    )
                    _MEMORY[(item.name, key)] = result
                    return result
        except (OSError, KeyError, ValueError):
            pass  # a damaged or stale cache file only costs a re-analysis
    from workers.geometry.analysis import analyse_mesh

    tick = time.perf_counter()
    analysis = analyse_mesh(item.vertices, item.faces, **ANALYSIS_SETTINGS)
    seconds = time.perf_counter() - tick
    descriptors = analysis.summary["descriptors"]
    png = analysis.files["best-view.png"][0]
    result = ItemAnalysis(
        descriptors={
            k: np.asarray(descriptors[k], dtype=np.float64) for k in _ranked_descriptors()
        },
        best_view=_decode_png(png),
        flat_boundary_fraction=float(analysis.summary["flat_boundary"]["fraction"]),
        seconds=seconds,
        cached=False,
    )
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(
            tmp,
            key=np.array(key),
            **result.descriptors,
            best_view_png=np.frombuffer(png, dtype=np.uint8),
            flat_boundary_fraction=np.array(result.flat_boundary_fraction),
            seconds=np.array(seconds),
        )
        os.replace(tmp, path)
    _MEMORY[(item.name, key)] = result
    return result


def _rowwise(method: str) -> Callable[[np.ndarray], np.ndarray]:
    """A harness metric from ``workers.geometry.retrieval.descriptor_distances``, so the
    bench ranks exactly as the product does."""

    def metric(x: np.ndarray) -> np.ndarray:
        from workers.geometry.retrieval import descriptor_distances as product_distances

        return np.stack([product_distances(row, x, method) for row in x])

    metric.__name__ = f"retrieval.descriptor_distances[{method}]"
    return metric


def _register_product_methods() -> None:
    """Every ranking method of the service that ranks by its descriptor directly, under the
    service's name and distance (``workers.geometry.retrieval_methods``): a method added
    there is in the bench too."""
    from workers.geometry.retrieval_methods import DESCRIPTORS, METHODS

    for name, ranking in METHODS.items():
        if ranking.reranks or ranking.learns:  # these need the others' labels: the served bench
            continue

        def function(item: Item, key: str = ranking.descriptor) -> np.ndarray:
            return item_analysis(item).descriptors[key]

        function.__qualname__ = function.__name__ = f"product_retrieval_{name}"
        summary = f"{DESCRIPTORS[ranking.descriptor].summary}: {ranking.summary} (analyse_mesh)"
        register("retrieval", name, metric=_rowwise(name), description=summary)(function)


_register_product_methods()


def best_view_image(item: Item, size: int = SIFTFLOW_SIZE) -> np.ndarray:
    """The item's grayscale best view downsampled to ``size`` x ``size`` (Pillow, Lanczos)."""
    from PIL import Image

    view = item_analysis(item).best_view
    if view.shape == (size, size):
        return view
    resized = Image.fromarray(view).resize((size, size), Image.Resampling.LANCZOS)
    return np.asarray(resized, dtype=np.uint8)


def prefilter_distances(items: Sequence[Item], size: int = PREFILTER_SIZE) -> np.ndarray:
    """L2 between ``size`` x ``size`` thumbnails of the best views (the cheap prefilter)."""
    thumbs = np.stack([best_view_image(item, size).astype(np.float64).ravel() for item in items])
    return _euclidean(thumbs / 255.0)


def _pairs_to_compute(n: int, mode: str, prefilter: np.ndarray | None, m: int) -> np.ndarray:
    """Ordered pairs (i, j), i != j, SIFT flow must align: all, or each query's top m and
    their reverse (for the symmetrised distance)."""
    if mode == "full":
        i, j = np.nonzero(~np.eye(n, dtype=bool))
        return np.column_stack([i, j])
    assert prefilter is not None
    masked = np.where(np.eye(n, dtype=bool), np.inf, prefilter)
    top = np.argsort(masked, axis=1, kind="stable")[:, :m]
    wanted = set()
    for i in range(n):
        for j in top[i]:
            wanted.add((i, int(j)))
            wanted.add((int(j), i))
    return np.array(sorted(wanted), dtype=np.int64).reshape(-1, 2)


def siftflow_matrices(
    items: Sequence[Item],
    *,
    mode: str = "full",
    rerank: int = SIFTFLOW_RERANK,
    size: int = SIFTFLOW_SIZE,
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """SIFT flow between best views: ``{"energy": D, "displacement": D}``.

    Each ordered pair is aligned once (``workers.geometry.siftflow.sift_flow``, default
    parameters), and both scores are read off the same flow: ``energy`` (alignment energy
    per pixel, the module's default score) and ``displacement`` (mean ``|u| + |v|``, the
    paper's score). Matrices are symmetrised, ``(d(a, b) + d(b, a)) / 2``.

    ``mode="full"`` aligns every ordered pair; ``mode="rerank"`` only each query's
    ``rerank`` nearest by :func:`prefilter_distances` (and the reverse pairs): those
    neighbours are ranked by SIFT flow, ahead of the rest, which keep their prefilter
    order (their distances are the prefilter distance plus an offset above every SIFT flow
    distance). Alignments are cached in ``<data>/analysis/siftflow-<size>.npz``.
    """
    if mode not in ("full", "rerank"):
        raise ValueError(f"unknown SIFT flow mode {mode!r}; use 'full' or 'rerank'")
    from workers.geometry.siftflow import sift_flow

    n = len(items)
    images = [best_view_image(item, size).astype(np.float64) for item in items]
    prefilter = prefilter_distances(items) if mode == "rerank" else None
    pairs = _pairs_to_compute(n, mode, prefilter, rerank)

    # a pair's flow depends on the two images and the parameters only: key by their digest
    keys = [hashlib.sha256(image.tobytes()).hexdigest()[:24] for image in images]
    cache_path = _data_dir(items[0]) / "analysis" / f"siftflow-{size}.npz"
    known: dict[tuple[str, str], tuple[float, float]] = {}
    if cache_path.is_file():
        try:
            with np.load(cache_path, allow_pickle=False) as stored:
                for a, b, e, dsp in zip(
                    stored["a"], stored["b"], stored["energy"], stored["displacement"], strict=True
                ):
                    known[(str(a), str(b))] = (float(e), float(dsp))
        except (OSError, KeyError, ValueError):
            known = {}

    def save() -> None:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        entries = sorted(known.items())
        tmp = cache_path.with_name(cache_path.name + ".tmp.npz")
        np.savez(
            tmp,
            a=np.array([a for (a, _), _ in entries]),
            b=np.array([b for (_, b), _ in entries]),
            energy=np.array([v[0] for _, v in entries], dtype=np.float64),
            displacement=np.array([v[1] for _, v in entries], dtype=np.float64),
        )
        os.replace(tmp, cache_path)

    energy = np.full((n, n), np.nan)
    displacement = np.full((n, n), np.nan)
    np.fill_diagonal(energy, 0.0)
    np.fill_diagonal(displacement, 0.0)
    todo = [(i, j) for i, j in pairs if (keys[i], keys[j]) not in known]
    tick = time.perf_counter()
    for done, (i, j) in enumerate(todo, start=1):
        r = sift_flow(images[i], images[j])
        known[(keys[i], keys[j])] = (r.energy / r.u.size, float(r.displacement))
        if done % 500 == 0 or done == len(todo):
            save()
            if progress:
                rate = (time.perf_counter() - tick) / done
                print(
                    f"siftflow: {done}/{len(todo)} pairs, {rate * 1000:.0f} ms a pair, "
                    f"{rate * (len(todo) - done):.0f} s to go",
                    file=sys.stderr,
                )
    for i, j in pairs:
        energy[i, j], displacement[i, j] = known[(keys[i], keys[j])]

    out = {}
    for name, d in (("energy", energy), ("displacement", displacement)):
        if mode == "full":
            out[name] = (d + d.T) / 2.0
            continue
        assert prefilter is not None
        computed = ~np.isnan(d)
        sym = np.where(computed & computed.T, (d + d.T) / 2.0, np.nan)
        offset = np.nanmax(sym) + 1.0
        out[name] = np.where(np.isnan(sym), offset + prefilter, sym)
    return out


def service_siftflow_matrix(items: Sequence[Item], *, progress: bool = False) -> np.ndarray:
    """SIFT-flow distances as the service ranks with them (``siftflow_rerank``: normalised
    strips, one alignment query to candidate, the candidate turned when its profile reads
    upside down): row i is query i against every other scan; not symmetrised, as a query's
    ranking needs only its own row. Cached in ``<data>/analysis/siftflow-service.npz``."""
    from workers.geometry.retrieval import siftflow_rerank

    views = [item_analysis(item).best_view for item in items]
    key = hashlib.sha256(b"".join(v.tobytes() for v in views)).hexdigest()[:24]
    cache_path = _data_dir(items[0]) / "analysis" / "siftflow-service.npz"
    if cache_path.is_file():
        with np.load(cache_path, allow_pickle=False) as stored:
            if str(stored["key"]) == key:
                return np.asarray(stored["d"])
    n = len(items)
    d = np.zeros((n, n))
    tick = time.perf_counter()
    for i in range(n):
        others = [j for j in range(n) if j != i]
        d[i, others] = siftflow_rerank(views[i], [views[j] for j in others])
        if progress:
            print(f"siftflow (service): {i + 1}/{n} queries, {time.perf_counter() - tick:.0f} s",
                  file=sys.stderr)  # fmt: skip
    cache_path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache_path, key=np.array(key), d=d)
    return d


def _siftflow_method(score: str, mode: str) -> Callable[[Sequence[Item]], np.ndarray]:
    def method(items: Sequence[Item]) -> np.ndarray:
        return siftflow_matrices(items, mode=mode)[score]

    return method


register(
    "retrieval",
    "siftflow",
    matrix=True,
    description=(
        f"SIFT flow energy per pixel between {SIFTFLOW_SIZE}^2 best views, all pairs, symmetrised"
    ),
)(_siftflow_method("energy", "full"))
register(
    "retrieval",
    "siftflow-displacement",
    matrix=True,
    description=(
        f"SIFT flow mean displacement (the paper's score) between {SIFTFLOW_SIZE}^2 best "
        "views, all pairs, symmetrised"
    ),
)(_siftflow_method("displacement", "full"))
register(
    "retrieval",
    "siftflow-rerank",
    matrix=True,
    description=(
        f"SIFT flow energy re-ranking the top {SIFTFLOW_RERANK} of L2 between "
        f"{PREFILTER_SIZE}^2 best-view thumbnails"
    ),
)(_siftflow_method("energy", "rerank"))
register(
    "retrieval",
    "best-view-l2",
    matrix=True,
    description=f"L2 between {PREFILTER_SIZE}^2 best-view thumbnails (the re-ranking prefilter)",
)(prefilter_distances)
