"""Configuration: one pydantic-settings class, read from ``HERITAGE_*`` environment variables."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Self

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

EMBEDDED_BROKER = "filesystem://"
GiB = 1024**3


class Settings(BaseSettings):
    """Every knob of the service and its workers.

    With nothing set, everything lives under ``./data/``: an SQLite database, a blob
    directory and a filesystem message queue, so ``heritage serve`` needs no server.
    """

    model_config = SettingsConfigDict(env_prefix="HERITAGE_", extra="ignore")

    data_dir: Path = Path("data")
    database_url: str = ""
    broker_url: str = ""
    blob_dir: Path | None = None

    embedded_worker: bool | None = Field(
        default=None,
        description="Start a worker as a child of `heritage serve` (default: if broker embedded)",
    )
    worker_concurrency: int = Field(default=1, ge=1, le=64)
    embedded_ingest_concurrency: int = Field(
        default=1, ge=1, le=64, description="Embedded mode: processes of the ingest worker"
    )
    embedded_work_concurrency: int = Field(
        default=1,
        ge=1,
        le=64,
        description="Embedded mode: processes of the worker for analysis, fabrication and "
        "similarity (apart from ingest, which never waits behind them)",
    )
    worker_memory_limit_gib: float = Field(
        default=6.0,
        ge=0,
        description="Data-segment limit (RLIMIT_DATA) of each worker process, GiB; 0: none. A "
        "job that needs more fails with 'Not enough memory' instead of taking the host down: "
        "6 GiB holds a 10 M-triangle scan's analysis (3.7 GiB) with room (docs/performance.md)",
    )
    worker_nice: int = Field(
        default=10,
        ge=0,
        le=19,
        description="CPU niceness of workers, so analysis yields to the API on a shared machine",
    )

    max_upload_bytes: int = Field(default=4 * GiB, ge=1)
    max_json_bytes: int = Field(
        default=1024**2,
        ge=1024,
        description="Largest JSON request body (a record, an order): past it a 413",
    )

    base_iri: str = Field(
        default="http://127.0.0.1:8000/",
        description="Prefix of every object, scan and file IRI; where the API is reachable "
        "(unset, `heritage serve` takes it from --host and --port)",
    )
    cors_origins: str = Field(
        default="",
        description="Comma-separated origins allowed to call the API from a browser (CORS); "
        "empty: none",
    )
    sparql_url: str = Field(
        default="",
        description="Oxigraph server (or a Fuseki dataset: prefix with 'fuseki+'), or "
        "unix:/path/to/socket; empty: `heritage serve` starts its embedded store (Oxigraph's "
        "engine on a private Unix socket) with its data under data/oxigraph",
    )
    sparql_restricted_url: str = Field(
        default="",
        description="The dataset signed-in roles query (the collection without private "
        "records), addressed as sparql_url; empty: the embedded store's, else none (those "
        "queries are refused with a 503)",
    )
    sparql_public_url: str = Field(
        default="",
        description="The dataset anonymous queries see (public records only), as "
        "sparql_restricted_url",
    )
    sparql_timeout_seconds: float = Field(default=10.0, gt=0)
    sparql_max_rows: int = Field(default=10_000, ge=0, description="0: no limit")
    sparql_max_result_bytes: int = Field(default=64 * 1024**2, ge=1024)
    sparql_anonymous_per_client: int = Field(
        default=2, ge=1, description="queries at once from one address without an API key"
    )
    sparql_anonymous_total: int = Field(
        default=4, ge=1, description="queries at once from all clients without an API key"
    )

    analysis_on_ingest: bool = Field(
        default=True,
        description="Queue the analysis (saliency, best view, descriptors) after every ingest",
    )
    analysis_target_faces: int = Field(
        default=100_000,
        ge=1_000,
        description="Saliency and the best view run on a quadric simplification to this size",
    )
    analysis_viewpoints: int = Field(default=300, ge=6, le=5000)
    enrichment_neighbours: int = Field(
        default=5, ge=1, le=100, description="Labelled neighbours that vote on a new scan"
    )
    enrichment_threshold: float = Field(
        # docs/retrieval.md: at 0.7 (calibrated) 85 % of the labelled set get a pattern, 95.7 %
        # of them right, leave one out (docs/bench/calibration.json)
        default=0.7,
        ge=0.0,
        le=1.0,
        description="Guesses below this confidence are not written",
    )
    analysis_view_size: int = Field(default=256, ge=32, le=2048)
    analysis_whole_mesh_faces: int = Field(
        default=2_000_000,
        ge=10_000,
        description="Scans with more faces are first reduced by vertex clustering to about "
        "this many (pictures, descriptors and the coloured mesh use that copy): the bound on "
        "the analysis's memory (docs/performance.md)",
    )
    similarity_prefilter: int = Field(
        default=32,  # docs/retrieval.md: p@4 0.33 at 32 vs 0.25 at 16; 1.6 s at 10k shapes
        ge=1,
        le=1000,
        description="Best-view prefilter: how many candidates SIFT flow re-ranks",
    )
    similarity_cache_entries: int = Field(
        default=1024,
        ge=0,
        le=1_000_000,
        description="Rankings kept per API process, by (query, method, prefilter, collection "
        "version); 0 turns the cache off",
    )
    costly_similarity_anonymous: bool = Field(
        default=False,
        description="Let clients without a key use the re-ranking methods (`siftflow`: up to "
        "a prefilter's worth of SIFT-flow alignments a query); cached answers are served to "
        "anyone either way",
    )
    costly_similarity_per_key: int = Field(
        default=1,
        ge=1,
        le=100,
        description="Re-ranking queries one key may have running at once (more get a 429)",
    )
    siftflow_fanout: bool | None = Field(
        default=None,
        description="Re-rank on the workers' `similarity` queue (a Celery group) rather than "
        "in the API process (default: when the broker is a server, not embedded)",
    )
    siftflow_fanout_chunk: int = Field(
        default=4, ge=1, le=1000, description="SIFT-flow alignments per fanned-out task"
    )
    siftflow_fanout_timeout_seconds: float = Field(
        default=30.0, gt=0, description="Wait this long for the workers, then align in the API"
    )
    result_backend_url: str = Field(
        default="",
        description="Celery result backend for fanned-out re-ranking (default: the broker's "
        "Redis, or files under data/broker/results when the broker is embedded)",
    )

    job_heartbeat_seconds: float = Field(default=10.0, gt=0)
    job_stale_seconds: float = Field(default=60.0, gt=0)
    job_sweep_seconds: float = Field(default=15.0, gt=0)
    job_republish_seconds: float = Field(default=3600.0, gt=0)
    job_max_attempts: int = Field(default=3, ge=1)
    job_time_limit_seconds: int = Field(default=6 * 3600, ge=1)
    broker_visibility_timeout_seconds: int = Field(default=12 * 3600, ge=1)

    @model_validator(mode="after")
    def _fill_defaults_and_check(self) -> Self:
        if not self.database_url:
            self.database_url = f"sqlite:///{(self.data_dir / 'heritage.sqlite3').as_posix()}"
        if not self.broker_url:
            self.broker_url = EMBEDDED_BROKER
        if self.blob_dir is None:
            self.blob_dir = self.data_dir / "blobs"
        if self.embedded_worker is None:
            self.embedded_worker = self.uses_embedded_broker
        if self.siftflow_fanout is None:
            self.siftflow_fanout = not self.uses_embedded_broker
        if not self.result_backend_url:
            self.result_backend_url = (
                f"file://{(self.broker_dir / 'results').resolve().as_posix()}"
                if self.uses_embedded_broker
                else self.broker_url
            )
        if self.job_stale_seconds < 2 * self.job_heartbeat_seconds:
            raise ValueError(
                "HERITAGE_JOB_STALE_SECONDS must be at least twice HERITAGE_JOB_HEARTBEAT_SECONDS, "
                "or a slow heartbeat makes a live job look dead"
            )
        if self.broker_visibility_timeout_seconds <= self.job_time_limit_seconds:
            raise ValueError(
                "HERITAGE_BROKER_VISIBILITY_TIMEOUT_SECONDS must exceed "
                "HERITAGE_JOB_TIME_LIMIT_SECONDS, or the broker redelivers jobs still running"
            )
        if not self.base_iri.startswith(("http://", "https://")) or not self.base_iri.endswith("/"):
            raise ValueError("HERITAGE_BASE_IRI must be an http(s) IRI ending in '/'")
        if not self.database_url.startswith(("sqlite", "postgresql")):
            raise ValueError(
                "HERITAGE_DATABASE_URL must be an sqlite:// or postgresql+psycopg:// URL"
            )
        return self

    @property
    def cors_origin_list(self) -> list[str]:
        return [o.strip().rstrip("/") for o in self.cors_origins.split(",") if o.strip()]

    @property
    def uses_embedded_broker(self) -> bool:
        return self.broker_url.startswith("filesystem")

    @property
    def oxigraph_dir(self) -> Path:
        return self.data_dir / "oxigraph"

    @property
    def broker_dir(self) -> Path:
        return self.data_dir / "broker"

    @property
    def blob_root(self) -> Path:
        assert self.blob_dir is not None  # filled by the validator
        return self.blob_dir


@lru_cache
def get_settings() -> Settings:
    """Settings of this process, read once from the environment."""
    return Settings()
