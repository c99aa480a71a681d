"""Retrieval and suggestions on queries the method was never tuned on (issue 17).

The collection is the labelled set of ``bench/eval`` (108 generator scans, seed 2026); each
query is ranked against it exactly as ``/similar`` ranks (the registry's distance on the
stored descriptor, ``SimilarityService.rank``'s functions), its own original left out.
The query splits:

- ``labelled``: the labelled scans themselves, leave one out (the tuned figure);
- ``decimated``: each scan QSlim-simplified to 10 % of its faces (``workers.geometry.simplify``);
- ``remeshed``: each scan re-triangulated by vertex clustering at its mean edge length
  (``workers.geometry.decimate.cluster_decimate``; the triangles of a voxel remesher, not
  the generator's grid);
- ``y-up``: each scan turned so +Y is up, as a glTF exporter writes it (the analysis
  estimates the up axis);
- ``seed 7``: the scans of another generator seed (``--untuned``, a set built by
  ``python -m bench.eval build --data D --seed 7``) as queries against the seed-2026
  collection.

Per split: p@1, p@4, mAP (of the pattern), and the service's suggestion rule (top pattern of
the 5 nearest, confidence ≥ the enrichment threshold and not novel): share suggested and
right among them. For the labelled split also the rows by query kind (moulds and bucks as
queries), the confusion matrix of the top vote, and a picture of every wrong top vote with
its query and four nearest best views (``--pictures``).

    python bench/bench_retrieval_splits.py --untuned /work/eval-untuned \
        --json appearance.json --pictures docs/pictures/retrieval_failures.png
    python bench/bench_retrieval_splits.py --method learned --untuned /work/eval-untuned \
        --json learned.json

``docs/bench/retrieval_splits.json`` holds both runs, under ``appearance`` and ``learned``.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.bench_served_retrieval import THRESHOLD, facet_vote, reliability  # noqa: E402
from bench.eval.dataset import load_dataset  # noqa: E402
from bench.eval.methods import ANALYSIS_SETTINGS, item_analysis  # noqa: E402
from workers.geometry.learned_metric import discriminant_distances, fit_discriminant  # noqa: E402
from workers.geometry.retrieval_methods import DEFAULT_METHOD, METHODS  # noqa: E402

VARIANTS = ("decimated", "remeshed", "y-up")
_CACHE_VERSION = 1


def variant_mesh(name: str, vertices: np.ndarray, faces: np.ndarray):
    """The scan as another tool would hand it over."""
    if name == "decimated":
        from workers.geometry.simplify import simplify

        return simplify(vertices, faces, target_faces=max(len(faces) // 10, 4))
    if name == "remeshed":
        from workers.geometry.decimate import cluster_decimate

        # a cell of the mean edge length keeps the density and replaces every triangle
        working = cluster_decimate(vertices, faces, target_faces=len(faces))
        return working.vertices, working.faces
    if name == "y-up":
        turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # z up -> y up
        return vertices @ turn.T, faces
    raise ValueError(name)


def variant_analysis(item, name: str, cache_dir: Path) -> tuple[dict, np.ndarray]:
    """Descriptors and best view of the item's variant, cached beside the set's analyses."""
    from PIL import Image

    from workers.geometry.analysis import analyse_mesh

    path = cache_dir / f"variant-{name}-{item.name}.npz"
    key = json.dumps([item.spec, ANALYSIS_SETTINGS, _CACHE_VERSION], sort_keys=True)
    if path.is_file():
        with np.load(path, allow_pickle=False) as stored:
            if str(stored["key"]) == key:
                descriptors = {k: stored[k] for k in stored.files if k not in ("key", "view")}
                return descriptors, stored["view"]
    vertices, faces = variant_mesh(name, item.vertices, item.faces)
    analysis = analyse_mesh(vertices, faces, **ANALYSIS_SETTINGS)
    descriptors = {
        k: np.asarray(v, dtype=np.float64) for k, v in analysis.summary["descriptors"].items()
    }
    with Image.open(io.BytesIO(analysis.files["best-view.png"][0])) as image:
        view = np.asarray(image.convert("L"), dtype=np.uint8)
    cache_dir.mkdir(parents=True, exist_ok=True)
    np.savez(path, key=np.array(key), view=view, **descriptors)
    return descriptors, view


def query_rows(
    method: str,
    queries: np.ndarray,
    collection: np.ndarray,
    own: list[int | None],
    labels: list[str],
) -> np.ndarray:
    """(q, n) distances as the service ranks; a query's own original excluded (+inf). A
    learning method is fitted on the collection's labels without the query's original, as
    the service leaves the query's own label out."""
    ranking = METHODS[method]
    out = np.empty((len(queries), len(collection)))
    fitted: dict[int | None, object] = {}
    for q, vector in enumerate(queries):
        metric = None
        if ranking.learns:
            if own[q] not in fitted:
                keep = [j for j in range(len(collection)) if j != own[q]]
                fitted[own[q]] = fit_discriminant(collection[keep], [labels[j] for j in keep])
            metric = fitted[own[q]]
        if metric is not None:
            out[q] = discriminant_distances(vector, collection, metric)  # type: ignore[arg-type]
        else:
            out[q] = ranking.distance(vector, collection)
        if own[q] is not None:
            out[q, own[q]] = np.inf
    return out


def split_scores(method, distances, query_labels, labels, novelty) -> dict:
    labels_arr = np.array(labels)
    p1 = p4 = ap = 0.0
    made = []
    for q, row in enumerate(distances):
        order = np.argsort(row, kind="stable")
        order = order[np.isfinite(row[order])]
        same = labels_arr[order] == query_labels[q]
        p1 += float(same[0])
        p4 += float(same[:4].mean())
        hits = np.flatnonzero(same)
        ap += float(np.mean((np.arange(len(hits)) + 1) / (hits + 1))) if len(hits) else 0.0
        votes = facet_vote(method, labels, row)
        novel = novelty is not None and float(row.min()) > novelty
        confidence = 0.0 if novel else votes[0].confidence
        made.append((votes[0].term, confidence, votes[0].term == query_labels[q]))
    n = len(distances)
    kept = [right for _, c, right in made if c >= THRESHOLD]
    return {
        "queries": n,
        "p@1": p1 / n,
        "p@4": p4 / n,
        "map": ap / n,
        "top_vote_right": sum(r for _, _, r in made) / n,
        "suggested": len(kept) / n,
        "right_among_suggested": (sum(kept) / len(kept)) if kept else None,
        "ece": reliability(made)["ece"],
        "votes": [(term, conf) for term, conf, _ in made],
    }


def confusion(votes, query_labels, classes) -> list[list[int]]:
    index = {c: i for i, c in enumerate(classes)}
    table = np.zeros((len(classes), len(classes)), dtype=int)
    for (term, _), truth in zip(votes, query_labels, strict=True):
        table[index[truth], index[term]] += 1
    return table.tolist()


def failure_sheet(path: Path, failures: list[tuple], views, labels) -> None:
    """One row per wrong top vote: the query's best view, then its four nearest."""
    from PIL import Image, ImageDraw

    cell, pad = 128, 18
    sheet = Image.new("L", (5 * cell, max(len(failures), 1) * (cell + pad)), 40)
    draw = ImageDraw.Draw(sheet)
    for r, (query_view, query_label, vote, nearest) in enumerate(failures):
        y = r * (cell + pad)
        tiles = [(query_view, f"query: {query_label} -> {vote}")]
        tiles += [(views[j], labels[j]) for j in nearest[:4]]
        for c, (image, caption) in enumerate(tiles):
            tile = Image.fromarray(image).resize((cell, cell))
            sheet.paste(tile, (c * cell, y + pad))
            draw.text((c * cell + 3, y + 3), caption[:24], fill=255)
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--method", default=DEFAULT_METHOD)
    parser.add_argument("--untuned", type=Path, help="a set of another seed (bench/eval build)")
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS))
    parser.add_argument("--json", type=Path)
    parser.add_argument("--pictures", type=Path)
    args = parser.parse_args()
    dataset = load_dataset()
    items = list(dataset.items)
    labels = [item.pattern for item in items]
    classes = sorted(set(labels))
    key = METHODS[args.method].descriptor
    novelty = METHODS[args.method].novelty_distance
    analyses = [item_analysis(item) for item in items]
    collection = np.array([a.descriptors[key] for a in analyses], dtype=np.float64)
    views = [a.best_view for a in analyses]
    cache_dir = Path(items[0].files["mesh"]).parent / "analysis"
    record: dict = {"method": args.method, "threshold": THRESHOLD, "splits": {}}

    def report(name: str, scores: dict) -> None:
        shown = {k: v for k, v in scores.items() if k != "votes"}
        record["splits"][name] = shown
        right = scores["right_among_suggested"]
        print(
            f"| {name} | {scores['queries']} | {scores['p@1']:.3f} | {scores['p@4']:.3f} "
            f"| {scores['map']:.3f} | {scores['top_vote_right']:.3f} | {scores['suggested']:.3f} "
            f"| {'-' if right is None else f'{right:.3f}'} | {scores['ece']:.3f} |",
            flush=True,
        )

    print("| split | queries | p@1 | p@4 | mAP | top vote right | suggested | right | ECE |")
    print("|---|---|---|---|---|---|---|---|---|")
    own = list(range(len(items)))
    base = query_rows(args.method, collection, collection, own, labels)
    labelled = split_scores(args.method, base, labels, labels, novelty)
    report("labelled (leave one out)", labelled)
    for kind in sorted({item.kind for item in items}):
        rows = [i for i, item in enumerate(items) if item.kind == kind]
        report(
            f"labelled, {kind} queries",
            split_scores(args.method, base[rows], [labels[i] for i in rows], labels, novelty),
        )
    record["classes"] = classes
    record["confusion_top_vote"] = confusion(labelled["votes"], labels, classes)
    failures = []
    for q, (term, _) in enumerate(labelled["votes"]):
        if term != labels[q]:
            nearest = [int(j) for j in np.argsort(base[q], kind="stable")[:4]]
            failures.append((views[q], labels[q], term, nearest))
    record["failures"] = [
        {"query": items[q].name, "truth": labels[q], "vote": term}
        for q, (term, _) in enumerate(labelled["votes"])
        if term != labels[q]
    ]
    if args.pictures:
        failure_sheet(args.pictures, failures, views, labels)
    for variant in args.variants:
        tick = time.perf_counter()
        vectors = np.array([variant_analysis(item, variant, cache_dir)[0][key] for item in items])
        rows = query_rows(args.method, vectors, collection, own, labels)
        report(variant, split_scores(args.method, rows, labels, labels, novelty))
        record["splits"][variant]["seconds"] = time.perf_counter() - tick
    if args.untuned:
        other = list(load_dataset(args.untuned).items)
        vectors = np.array([item_analysis(item).descriptors[key] for item in other])
        rows = query_rows(args.method, vectors, collection, [None] * len(other), labels)
        truth = [i.pattern for i in other]
        report("seed 7 queries", split_scores(args.method, rows, truth, labels, novelty))
    if args.json:
        args.json.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
