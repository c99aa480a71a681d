"""Benchmark of retrieval at collection scale: "Retrieval among 10,000 shapes (best views
precomputed): a query answered in at most 2 s on 2 cores with the prefilter".

Builds a collection of ``--shapes`` analysed scans in a fresh temporary data directory (a
migrated SQLite database, or a fresh database on the PostgreSQL server of
``--database-url``, dropped afterwards; a blob store): per shape a ready Scan, a succeeded
analysis Job and a ScanFeatures row whose best view (256 x 256 grayscale PNG) is in the blob
store. The best views are the 108 real ones the evaluation harness caches in
``bench/eval/data/analysis/*.npz``, augmented into distinct images (circular shifts, flips,
zoom crops, gamma and contrast, noise); without them, synthetic textured views (the output
says which). Images, blobs and features are cached under ``--cache-dir`` between runs; the
database rows are inserted afresh each run.

Then ``--queries`` query views not in the collection (augmented differently: other draws
and a small rotation) are ranked through ``SimilarityService.rank``, as ``GET /searches/{id}``
does, timing per query the whole call, the part before re-ranking (database read and
prefilter), the re-ranking and what follows it, for:

* ``d2`` and ``saliency-histogram`` (descriptor distances over the whole collection);
* ``siftflow`` with the in-process :class:`LocalReranker`;
* ``siftflow`` with the :class:`CeleryReranker`, for each ``--chunk``, against a real Redis
  broker and a real worker (``python -m service.cli worker --queues similarity
  --concurrency 2``) started here and stopped at the end.

Each variant gets a warm-up query first (numba compiles or loads its cache, the service
loads its in-memory matrix of the collection), reported apart. Also reported: this process's
CPU time per query (wall time far above it means the query waited for a busy machine), the
load average, and a fingerprint of the code measured.
Writes the figures under ``runs[<backend>]`` of ``--out`` (other backends' runs are kept).

    .venv/bin/python bench/bench_retrieval_scale.py [--shapes 10000] [--queries 10]
        [--prefilter 16] [--chunk 4 8] [--broker-url redis://127.0.0.1:6379/14]
        [--database-url postgresql+psycopg://postgres@127.0.0.1:5432/postgres]
        [--concurrency 2] [--worker-nice N] [--no-celery] [--cache-dir DIR] [--no-cache]
        [--build-only] [--out docs/bench/retrieval_scale.json]
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import platform
import secrets
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numba
import numpy as np
from PIL import Image

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from sqlalchemy import create_engine, func, insert, select, text  # noqa: E402
from sqlalchemy.engine import make_url  # noqa: E402
from sqlalchemy.orm import Session, sessionmaker  # noqa: E402

from service.blobs import BlobStore  # noqa: E402
from service.db import make_engine, make_session_factory  # noqa: E402
from service.jobs.models import Job, JobStatus  # noqa: E402
from service.migrate import upgrade  # noqa: E402
from service.scans.models import Scan, ScanStatus  # noqa: E402
from service.settings import Settings  # noqa: E402
from service.similarity.models import ScanFeatures  # noqa: E402
from service.similarity.rerank import (  # noqa: E402
    CeleryReranker,
    LocalReranker,
    Reranked,
    Reranker,
)
from service.similarity.service import QueryFeatures, SimilarityService  # noqa: E402
from workers.geometry.pictures import png_bytes  # noqa: E402
from workers.geometry.retrieval import view_vector  # noqa: E402
from workers.geometry.strip_descriptor import strip_sift  # noqa: E402

REAL_VIEWS_DIR = REPO_ROOT / "bench" / "eval" / "data" / "analysis"
DEFAULT_OUT = REPO_ROOT / "docs" / "bench" / "retrieval_scale.json"
BASE_IRI = "http://127.0.0.1:8000/"
VIEW_SIZE = 256
TARGET_SECONDS = 2.0
K = 10
CACHE_VERSION = 1
#: The code measured, fingerprinted in the output (it changes between runs).
MEASURED_CODE = (
    "service/similarity/service.py",
    "service/similarity/repository.py",
    "service/similarity/rerank.py",
    "workers/geometry/retrieval.py",
    "workers/geometry/retrieval_methods.py",
    "workers/geometry/siftflow",  # a package: every module in it
    "workers/tasks/similarity.py",
    "workers/celery_app.py",
)


# --------------------------------------------------------------------------- best views


@dataclass(frozen=True)
class Source:
    """One base shape that augmentations are made from."""

    name: str
    view: np.ndarray  # (256, 256) uint8
    d2: np.ndarray  # (64,)
    saliency_histogram: np.ndarray  # (32,)
    flat_boundary_fraction: float


def real_sources(directory: Path) -> list[Source]:
    """The evaluation harness's cached analyses (skipping its SIFT-flow caches and files
    being rewritten by a running evaluation)."""
    sources = []
    for path in sorted(directory.glob("*.npz")):
        if path.name.startswith("siftflow-") or ".tmp" in path.name:
            continue
        try:
            with np.load(path, allow_pickle=False) as stored:
                png = stored["best_view_png"].tobytes()
                d2, saliency = stored["d2"].copy(), stored["saliency_histogram"].copy()
                fraction = float(stored["flat_boundary_fraction"])
            with Image.open(io.BytesIO(png)) as image:
                view = np.asarray(image.convert("L"), dtype=np.uint8).copy()
        except (OSError, KeyError, ValueError):
            continue
        if view.shape == (VIEW_SIZE, VIEW_SIZE) and len(d2) == 64 and len(saliency) == 32:
            sources.append(Source(path.stem, view, d2, saliency, fraction))
    return sources


def synthetic_sources(count: int = 108, seed: int = 11) -> list[Source]:
    """Smooth random textures on an elliptical silhouette over black, like a rendered relief."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:VIEW_SIZE, 0:VIEW_SIZE] / (VIEW_SIZE - 1) - 0.5
    sources = []
    for n in range(count):
        texture = gaussian_filter(rng.standard_normal((VIEW_SIZE, VIEW_SIZE)), rng.uniform(1.5, 5))
        texture = (texture - texture.min()) / np.ptp(texture)
        ax, ay = rng.uniform(0.3, 0.48, size=2)
        inside = (x / ax) ** 2 + (y / ay) ** 2 <= 1
        view = np.where(inside, 40 + 200 * texture, 0).astype(np.uint8)
        sources.append(
            Source(
                f"synthetic-{n:03d}",
                view,
                rng.dirichlet(np.ones(64)),
                rng.dirichlet(np.ones(32)),
                float(rng.uniform(0.0, 0.3)),
            )
        )
    return sources


def augment(view: np.ndarray, rng: np.random.Generator, *, rotate: bool = False) -> np.ndarray:
    """A plausible other best view of a similar shape: the images must be distinct, and the
    prefilter and SIFT flow must have real work to do (not exact copies)."""
    image = np.roll(view, tuple(rng.integers(-24, 25, size=2)), axis=(0, 1))
    if rng.random() < 0.5:
        image = image[:, ::-1]
    if rng.random() < 0.5:
        image = image[::-1, :]
    side = int(VIEW_SIZE * rng.uniform(0.85, 1.0))
    top, left = rng.integers(0, VIEW_SIZE - side + 1, size=2)
    picture = Image.fromarray(np.ascontiguousarray(image[top : top + side, left : left + side]))
    picture = picture.resize((VIEW_SIZE, VIEW_SIZE), Image.Resampling.BILINEAR)
    if rotate:  # the queries' own augmentation, so none equals a collection view
        picture = picture.rotate(float(rng.uniform(-6, 6)), Image.Resampling.BILINEAR)
    out = np.asarray(picture, dtype=np.float64) / 255
    out = out ** rng.uniform(0.7, 1.4)
    out = (out - out.mean()) * rng.uniform(0.8, 1.2) + out.mean()
    out = out * 255 + rng.normal(0, rng.uniform(0.5, 6), size=out.shape)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def jitter(histogram: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A descriptor histogram perturbed by a few per cent, still summing as before."""
    noisy = np.clip(histogram * (1 + 0.05 * rng.standard_normal(histogram.shape)), 0, None)
    return noisy * (histogram.sum() / max(noisy.sum(), 1e-12))


# --------------------------------------------------------------------------- the collection


@dataclass
class Features:
    """Per shape (or query): its source index and the columns of a ScanFeatures row."""

    source: np.ndarray  # (n,) int
    d2: np.ndarray  # (n, 64)
    saliency_histogram: np.ndarray  # (n, 32)
    flat_boundary_fraction: np.ndarray  # (n,)
    view_vector: np.ndarray  # (n, 256)
    appearance: np.ndarray  # (n, 288): strip_sift of the view, then the saliency histogram
    best_view_sha256: np.ndarray  # (n,) str

    def save(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **self.__dict__)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> Features:
        with np.load(path, allow_pickle=False) as stored:
            return cls(**{name: stored[name] for name in stored.files})

    def query(self, i: int) -> QueryFeatures:
        return QueryFeatures(
            self.descriptors(i),
            str(self.best_view_sha256[i]),
            float(self.flat_boundary_fraction[i]),
        )

    def descriptors(self, i: int) -> dict[str, list[float]]:
        return {
            "d2": self.d2[i].tolist(),
            "saliency_histogram": self.saliency_histogram[i].tolist(),
            "view_vector": self.view_vector[i].tolist(),
            "appearance": self.appearance[i].tolist(),
        }


def make_features(
    sources: Sequence[Source],
    picks: Sequence[int],
    rng: np.random.Generator,
    blobs: BlobStore,
    *,
    rotate: bool,
    exclude: set[str],
) -> Features:
    """An augmented view of ``sources[i]`` for each i in ``picks``, each distinct and none
    in ``exclude``; their PNGs go to the blob store (fsync'd each, hence the threads)."""
    seen = set(exclude)
    rows: dict[str, list[object]] = {name: [] for name in Features.__dataclass_fields__}
    pngs = []
    for index in picks:
        source = sources[index]
        while True:
            view = augment(source.view, rng, rotate=rotate)
            png = png_bytes(view)
            sha = hashlib.sha256(png).hexdigest()
            if sha not in seen:
                break
        seen.add(sha)
        pngs.append(png)
        rows["source"].append(index)
        rows["d2"].append(jitter(source.d2, rng))
        rows["saliency_histogram"].append(jitter(source.saliency_histogram, rng))
        fraction = source.flat_boundary_fraction + 0.005 * rng.standard_normal()
        rows["flat_boundary_fraction"].append(float(np.clip(fraction, 0, 1)))
        rows["view_vector"].append(view_vector(view))
        histogram = rows["saliency_histogram"][-1]
        rows["appearance"].append(np.concatenate([strip_sift(view), histogram]))  # type: ignore[list-item]
        rows["best_view_sha256"].append(sha)
    with ThreadPoolExecutor(8) as pool:
        stored = list(pool.map(blobs.put_bytes, pngs))
    assert stored == rows["best_view_sha256"]
    return Features(**{name: np.array(values) for name, values in rows.items()})


@dataclass
class Built:
    collection: Features
    queries: Features  # one more than timed: the last is the warm-up
    origin: str  # where the best views came from
    blob_dir: Path  # every view of both
    seconds: float  # building (0 from the cache)


def build_or_load(cache: Path, shapes: int, queries: int, seed: int) -> Built:
    """The collection's and the queries' features and views, from the cache when it holds
    this configuration."""
    tick = time.perf_counter()
    sources = real_sources(REAL_VIEWS_DIR)
    if sources:
        origin = f"real: {len(sources)} best views from {REAL_VIEWS_DIR.relative_to(REPO_ROOT)}"
    else:
        sources = synthetic_sources()
        origin = f"SYNTHETIC textured views ({len(sources)}): no real best views were found"
    fingerprint = hashlib.sha256(b"".join(png_bytes(s.view) for s in sources)).hexdigest()[:12]
    key = f"v{CACHE_VERSION}-{fingerprint}-{shapes}-{queries}-seed{seed}"
    directory = cache / key
    collection_path, queries_path = directory / "collection.npz", directory / "queries.npz"
    blob_dir = directory / "blobs"
    if collection_path.is_file() and queries_path.is_file():
        print(f"collection: from the cache {directory}")
        collection, query_set = Features.load(collection_path), Features.load(queries_path)
        return Built(collection, query_set, origin, blob_dir, 0.0)
    print(f"collection: building {shapes} shapes ({origin}) in {directory}")
    directory.mkdir(parents=True, exist_ok=True)
    blobs = BlobStore(blob_dir)
    rng = np.random.default_rng(seed)
    picks = [n % len(sources) for n in range(shapes)]
    collection = make_features(sources, picks, rng, blobs, rotate=False, exclude=set())
    # queries from sources spread over the classes (the names sort by class), plus a warm-up
    query_rng = np.random.default_rng(seed + 1_000_003)
    picks = [(37 * n + 5) % len(sources) for n in range(queries + 1)]
    taken = set(collection.best_view_sha256.tolist())
    query_set = make_features(sources, picks, query_rng, blobs, rotate=True, exclude=taken)
    collection.save(collection_path)
    query_set.save(queries_path)
    return Built(collection, query_set, origin, blob_dir, time.perf_counter() - tick)


def insert_collection(sessions: sessionmaker[Session], features: Features) -> list[str]:
    """Scan, Job and ScanFeatures rows in bulk (executemany, 1,000 rows a statement);
    returns the scan ids in the order of ``features``."""
    now = datetime.now(UTC)
    scan_ids = [str(uuid.uuid4()) for _ in features.source]
    job_ids = [str(uuid.uuid4()) for _ in features.source]
    scans = [
        {
            "id": scan_id,
            "sha256": secrets.token_hex(32),
            "filename": f"shape-{n:05d}.ply",
            "format": "ply",
            "size_bytes": 1_000_000,
            "status": ScanStatus.ready.value,
            "vertex_count": 20_000,
            "face_count": 40_000,
            "units": "mm",
            "created_at": now,
            "updated_at": now,
            "ingested_at": now,
        }
        for n, scan_id in enumerate(scan_ids)
    ]
    jobs = [
        {
            "id": job_id,
            "kind": "analysis",
            "scan_id": scan_id,
            "status": JobStatus.succeeded.value,
            "progress": 1.0,
            "params": {},
            "attempts": 1,
            "created_at": now,
            "started_at": now,
            "finished_at": now,
        }
        for scan_id, job_id in zip(scan_ids, job_ids, strict=True)
    ]
    rows = [
        {
            "scan_id": scan_id,
            "job_id": job_id,
            "descriptors": features.descriptors(n),
            "flat_boundary_fraction": float(features.flat_boundary_fraction[n]),
            "best_view_sha256": str(features.best_view_sha256[n]),
            "updated_at": now,
        }
        for n, (scan_id, job_id) in enumerate(zip(scan_ids, job_ids, strict=True))
    ]
    with sessions() as session:
        for model, values in ((Scan, scans), (Job, jobs), (ScanFeatures, rows)):
            for start in range(0, len(values), 1000):
                session.execute(insert(model), values[start : start + 1000])
        session.commit()
    return scan_ids


# --------------------------------------------------------------------------- infrastructure


@contextmanager
def database(url: str | None, data_dir: Path) -> Iterator[str]:
    """A migrated, empty database: SQLite in ``data_dir``, or a fresh database on the
    PostgreSQL server of ``url``, dropped on the way out."""
    if url is None:
        sqlite_url = f"sqlite:///{(data_dir / 'heritage.sqlite3').as_posix()}"
        upgrade(sqlite_url)
        yield sqlite_url
        return
    name = f"heritage_bench_{secrets.token_hex(4)}"
    admin = create_engine(url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        database_url = make_url(url).set(database=name).render_as_string(hide_password=False)
        upgrade(database_url)
        yield database_url
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@contextmanager
def worker(env: dict[str, str], log_path: Path, concurrency: int = 2) -> Iterator[None]:
    """A real ``heritage worker`` on the similarity queue, in its own process group, so that
    SIGTERM reaches its pool children too; stopped however the block ends."""
    child_env = {k: v for k, v in os.environ.items() if not k.startswith("HERITAGE_")}
    child_env |= env | {"PYTHONPATH": str(REPO_ROOT)}
    command = [sys.executable, "-m", "service.cli", "worker", "--queues", "similarity"]
    command += ["--concurrency", str(concurrency)]
    with open(log_path, "wb") as log:
        process = subprocess.Popen(
            command,
            env=child_env,
            stdout=log,
            stderr=subprocess.STDOUT,
            cwd=REPO_ROOT,
            start_new_session=True,
        )
    try:
        deadline = time.monotonic() + 120
        while b"ready." not in log_path.read_bytes():
            if process.poll() is not None:
                raise RuntimeError(f"the worker exited:\n{log_path.read_text()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"the worker is not ready:\n{log_path.read_text()}")
            time.sleep(0.1)
        print(f"worker ready (pid {process.pid}): {' '.join(command)}")
        yield
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


# --------------------------------------------------------------------------- timing


class Stopwatch:
    """Wraps a reranker to note when ``rank`` hands it the candidates: what came before is
    the database read and the prefilter."""

    def __init__(self, inner: Reranker) -> None:
        self.inner = inner
        self.entered = 0.0

    def __call__(self, query_view: str, candidate_views: Sequence[str]) -> Reranked:
        self.entered = time.perf_counter()
        return self.inner(query_view, candidate_views)


def time_variant(
    sessions: sessionmaker[Session],
    queries: Features,
    source_of: dict[str, int],
    *,
    method: str,
    reranker: Reranker | None,
    prefilter: int,
) -> tuple[float, list[dict[str, Any]]]:
    """The seconds of a warm-up query (the last query: numba loads its cache, the service
    loads the collection's matrix), then a record of each other query."""
    stopwatch = Stopwatch(reranker) if reranker is not None else None
    out = []
    cold = 0.0
    count = len(queries.source) - 1
    for i in [count, *range(count)]:
        start, cpu = time.perf_counter(), time.process_time()
        with sessions() as session:
            ranking = SimilarityService(session, BASE_IRI).rank(
                queries.query(i), k=K, method=method, reranker=stopwatch, prefilter=prefilter
            )
        total = time.perf_counter() - start
        if i == count:
            cold = total
            continue
        # CPU of this process, all threads: on a shared machine, wall time >> CPU time
        # tells that the query waited for the cores (not counted: the workers' CPU)
        record: dict[str, Any] = {"total_s": total, "cpu_s": time.process_time() - cpu}
        if ranking.reranked is not None and stopwatch is not None:
            before = stopwatch.entered - start
            record |= {
                "before_rerank_s": before,
                "rerank_s": ranking.reranked.seconds,
                "after_rerank_s": total - before - ranking.reranked.seconds,
                "where": ranking.reranked.where,
                "tasks": ranking.reranked.tasks,
            }
        # sanity: how many of the 10 come from the query's own source view
        same = [source_of[m.scan_id] == int(queries.source[i]) for m in ranking.matches]
        record["same_source_in_top"] = int(sum(same))
        out.append(record)
    return cold, out


def prefilter_anatomy(
    sessions: sessionmaker[Session], queries: Features, prefilter: int
) -> dict[str, float]:
    """The prefilter's database work taken apart (median seconds): reading every view
    vector (what a query costs when the service has no matrix of the collection in memory,
    or its copy is stale), making the matrix, L2 and argsort, and the check of the
    table's stamp (row count, latest update) that tells whether a kept matrix is stale."""
    names = ("fetch_rows_s", "to_array_s", "l2_argsort_s", "stamp_check_s")
    parts: dict[str, list[float]] = {name: [] for name in names}
    statement = select(
        ScanFeatures.scan_id, ScanFeatures.descriptors["view_vector"], ScanFeatures.best_view_sha256
    )
    stamp = select(func.count(), func.max(ScanFeatures.updated_at)).select_from(ScanFeatures)
    for i in range(len(queries.source) - 1):
        with sessions() as session:
            t0 = time.perf_counter()
            rows = session.execute(statement).all()  # JSON text parsed here
            t1 = time.perf_counter()
            collection = np.array([row[1] for row in rows], dtype=np.float64)
            t2 = time.perf_counter()
            coarse = np.linalg.norm(collection - queries.view_vector[i], axis=1)
            np.argsort(coarse, kind="stable")[:prefilter]
            t3 = time.perf_counter()
            session.execute(stamp).one()
            t4 = time.perf_counter()
        for name, seconds in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            parts[name].append(seconds)
    return {name: statistics.median(values) for name, values in parts.items()}


def summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for field in ("total_s", "before_rerank_s", "rerank_s", "after_rerank_s", "cpu_s"):
        values = [float(r[field]) for r in records if field in r]
        if values:
            out[field] = {"median": statistics.median(values), "max": max(values)}
    wheres = {str(r["where"]) for r in records if "where" in r}
    if wheres:
        out["where"] = sorted(wheres)
    out["met_target"] = max(float(r["total_s"]) for r in records) <= TARGET_SECONDS
    return out


def print_table(variants: dict[str, dict[str, Any]]) -> None:
    """Median / max seconds per variant, one row each."""
    columns = {
        "total": "total_s",
        "before rerank": "before_rerank_s",
        "rerank": "rerank_s",
        "after": "after_rerank_s",
        "CPU (here)": "cpu_s",
    }
    head = "".join(f"{c:>18}" for c in columns)
    print(f"{'median / max s':<26}{head}{'warm-up':>10}  target  where")
    for name, result in variants.items():
        stats = result["summary"]
        cells = [
            f"{stats[f]['median']:.3f} / {stats[f]['max']:.3f}" if f in stats else "-"
            for f in columns.values()
        ]
        verdict = "met" if stats["met_target"] else "MISSED"
        where = ",".join(stats.get("where", ["-"]))
        row = "".join(f"{c:>18}" for c in cells)
        print(f"{name:<26}{row}{result['cold_s']:>10.3f}  {verdict:<6}  {where}")


# --------------------------------------------------------------------------- main


def code_fingerprint() -> dict[str, str]:
    def digest(path: Path) -> str:
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        hashed = hashlib.sha256()
        for file in files:
            hashed.update(file.read_bytes())
        return hashed.hexdigest()[:12]

    return {name: digest(REPO_ROOT / name) for name in MEASURED_CODE}


def run(args: argparse.Namespace) -> dict[str, Any]:
    cache = args.cache_dir
    owned_cache = args.no_cache
    if owned_cache:
        cache = Path(tempfile.mkdtemp(prefix="heritage-retrieval-cache-"))
    data_dir = Path(tempfile.mkdtemp(prefix="heritage-retrieval-scale-"))
    # workers.celery_app, imported below, builds an app from the environment at import
    # time: point it at the temporary directory rather than ./data
    os.environ["HERITAGE_DATA_DIR"] = str(data_dir)
    load_at_start = os.getloadavg()[0]  # the machine may be shared: say how busy it was
    code = code_fingerprint()
    try:
        built = build_or_load(cache, args.shapes, args.queries, args.seed)
        collection, queries, blob_dir = built.collection, built.queries, built.blob_dir
        backend = "postgresql" if args.database_url else "sqlite"
        with database(args.database_url, data_dir) as database_url:
            engine = make_engine(database_url)
            sessions = make_session_factory(engine)
            tick = time.perf_counter()
            scan_ids = insert_collection(sessions, collection)
            insert_s = time.perf_counter() - tick
            print(f"inserted {len(scan_ids)} scans, jobs and features in {insert_s:.1f} s")
            source_of = dict(zip(scan_ids, collection.source.tolist(), strict=True))
            blobs = BlobStore(blob_dir)

            variants: dict[str, dict[str, Any]] = {}

            def measure(name: str, method: str, reranker: Reranker | None) -> None:
                cold, records = time_variant(
                    sessions, queries, source_of, method=method, reranker=reranker,
                    prefilter=args.prefilter,
                )  # fmt: skip
                variants[name] = {"summary": summary(records), "cold_s": cold, "queries": records}
                print(f"  {name}: median {variants[name]['summary']['total_s']['median']:.3f} s")

            for method in ("appearance", "strip-sift", "d2", "saliency-histogram"):
                measure(method, method, None)
            anatomy = prefilter_anatomy(sessions, queries, args.prefilter)
            measure("siftflow/local", "siftflow", LocalReranker(blobs))
            if not args.no_celery:
                measure_celery(args, data_dir, database_url, blob_dir, blobs, measure)
            engine.dispose()
    finally:
        shutil.rmtree(data_dir, ignore_errors=True)
        if owned_cache:
            shutil.rmtree(cache, ignore_errors=True)

    print(
        f"\n{args.shapes} shapes, {backend}, prefilter M = {args.prefilter}, k = {K}, "
        f"{args.queries} queries; best views {built.origin}"
    )
    print_table(variants)
    print(
        "the prefilter's database work, taken apart (median s): "
        + ", ".join(f"{k} {v:.3f}" for k, v in anatomy.items())
    )
    return {
        "requirement": "a query among 10,000 shapes answered in at most 2 s on 2 cores "
        "with the prefilter",
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {
            "cpu_count": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
            "load_average_1min": {"start": load_at_start, "end": os.getloadavg()[0]},
            # SIFT flow's kernels are numba-parallel: threads per process (NUMBA_NUM_THREADS)
            "numba_threads": numba.config.NUMBA_NUM_THREADS,
        },
        "worker": None
        if args.no_celery
        else {
            "concurrency": args.concurrency,
            "nice": Settings().worker_nice if args.worker_nice is None else args.worker_nice,
        },
        "code_sha256": code,
        # the worker imports the code when it starts: an edit meanwhile is measured there
        "code_changed_during_run": code_fingerprint() != code,
        "shapes": args.shapes,
        "queries": args.queries,
        "k": K,
        "prefilter": args.prefilter,
        "backend": backend,
        "broker": None if args.no_celery else args.broker_url,
        "best_views": built.origin,
        "build_s": built.seconds,
        "insert_s": insert_s,
        "target_s": TARGET_SECONDS,
        "before_rerank_anatomy_s": anatomy,
        "variants": variants,
    }


def measure_celery(
    args: argparse.Namespace,
    data_dir: Path,
    database_url: str,
    blob_dir: Path,
    blobs: BlobStore,
    measure: Callable[[str, str, Reranker | None], None],
) -> None:
    import redis

    from service.queue import create_celery

    client = redis.Redis.from_url(args.broker_url)
    client.flushdb()  # no stale messages or results from an earlier run
    client.close()
    env = {
        "HERITAGE_DATA_DIR": str(data_dir),
        "HERITAGE_DATABASE_URL": database_url,
        "HERITAGE_BROKER_URL": args.broker_url,
        "HERITAGE_RESULT_BACKEND_URL": args.broker_url,
        "HERITAGE_BLOB_DIR": str(blob_dir),
    }
    if args.worker_nice is not None:
        env["HERITAGE_WORKER_NICE"] = str(args.worker_nice)
    settings = Settings(
        data_dir=data_dir,
        database_url=database_url,
        broker_url=args.broker_url,
        result_backend_url=args.broker_url,
        blob_dir=blob_dir,
    )
    celery = create_celery(settings)
    try:
        with worker(env, data_dir / "worker.log", concurrency=args.concurrency):
            for chunk in args.chunk:
                reranker = CeleryReranker(
                    celery, blobs, chunk=chunk, timeout=settings.siftflow_fanout_timeout_seconds
                )
                measure(f"siftflow/celery chunk={chunk}", "siftflow", reranker)
    finally:
        celery.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shapes", type=int, default=10_000)
    parser.add_argument("--queries", type=int, default=10)
    parser.add_argument("--prefilter", type=int, default=16, help="candidates SIFT flow re-ranks")
    parser.add_argument("--chunk", type=int, nargs="+", default=[4, 8])
    parser.add_argument("--concurrency", type=int, default=2, help="worker pool processes")
    parser.add_argument(
        "--worker-nice", type=int, help="the worker's niceness (default: the service's, 10)"
    )
    parser.add_argument(
        "--database-url",
        help="a PostgreSQL server URL (postgresql+psycopg://...): the bench creates a fresh "
        "database there and drops it afterwards; default: SQLite in a temporary directory",
    )
    parser.add_argument("--broker-url", default="redis://127.0.0.1:6379/14", help="flushed!")
    parser.add_argument("--no-celery", action="store_true", help="skip the Celery reranker")
    parser.add_argument(
        "--cache-dir", type=Path, default=Path(tempfile.gettempdir()) / "heritage-retrieval-scale"
    )
    parser.add_argument("--no-cache", action="store_true", help="build in a throwaway cache")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--build-only", action="store_true", help="fill the cache and exit")
    args = parser.parse_args()
    # a SIGTERM must unwind like Ctrl-C, so that the worker is stopped and the PostgreSQL
    # database and the temporary directory are removed on the way out
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    if args.build_only:
        build_or_load(args.cache_dir, args.shapes, args.queries, args.seed)
        return

    result = run(args)
    if result["code_changed_during_run"]:
        print("WARNING: the measured code changed during the run; the figures mix versions")
    # one file for both backends: keep the other backend's run
    document: dict[str, Any] = {"runs": {}}
    if args.out.is_file():
        with suppress(ValueError):
            document = json.loads(args.out.read_text())
    document.setdefault("runs", {})[result["backend"]] = result
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(document, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
