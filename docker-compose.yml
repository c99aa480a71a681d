# The scaled-out form: API + N Celery workers + PostgreSQL + Redis, with one shared blob
# volume. `docker compose up --scale worker=4` for more workers; workers on other machines
# need the same HERITAGE_* URLs and the blob volume (e.g. over NFS) mounted at /data.
x-heritage-env: &heritage-env
  HERITAGE_DATABASE_URL: postgresql+psycopg://heritage:heritage@postgres:5432/heritage
  HERITAGE_BROKER_URL: redis://redis:6379/0
  HERITAGE_DATA_DIR: /data
  HERITAGE_EMBEDDED_WORKER: "false"
  HERITAGE_SPARQL_URL: http://triplestore:7878
  # the collection as signed-in roles and as anyone may see it: a store each (docs/access.md)
  HERITAGE_SPARQL_RESTRICTED_URL: http://triplestore-restricted:7878
  HERITAGE_SPARQL_PUBLIC_URL: http://triplestore-public:7878
  HERITAGE_BASE_IRI: http://localhost:8000/

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: heritage
      POSTGRES_PASSWORD: heritage
      POSTGRES_DB: heritage
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U heritage -d heritage"]
      interval: 5s
      timeout: 3s
      retries: 20

  redis:
    image: redis:7
    # Jobs live in PostgreSQL; Redis holds only messages, and the API's sweeper republishes
    # any it loses, but append-only keeps restarts cheap.
    command: ["redis-server", "--appendonly", "yes"]
    volumes: [redisdata:/data]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20

  triplestore: &triplestore
    # Oxigraph server, from the same image (the oxigraph package ships the binary). A union
    # default graph lets researchers query the whole collection without GRAPH clauses.
    # Oxigraph takes writes from anyone who reaches it: it is on the internal `store`
    # network only, which nothing but the API joins, and no port is published.
    build: .
    networks: [store]
    command: ["oxigraph", "serve", "--location", "/store", "--bind", "0.0.0.0:7878",
              "--union-default-graph", "--timeout-s", "10"]
    volumes: [triples:/store]
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:7878/query?query=ASK%7B%7D', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 10

  triplestore-restricted:
    <<: *triplestore
    volumes: [triples-restricted:/store]

  triplestore-public:
    <<: *triplestore
    volumes: [triples-public:/store]

  migrate:
    build: .
    command: ["heritage", "migrate"]
    environment: *heritage-env
    depends_on:
      postgres: {condition: service_healthy}
    restart: "no"

  api:
    build: .
    command: ["heritage", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment: *heritage-env
    networks: [default, store]
    ports: ["8000:8000"]
    volumes: [blobs:/data]
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_healthy}
      triplestore: {condition: service_healthy}
      triplestore-restricted: {condition: service_healthy}
      triplestore-public: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 10

  worker-ingest:
    # ingest apart, as `heritage serve` runs it: an upload never waits behind an analysis
    build: .
    command: ["heritage", "worker", "--queues", "ingest", "--concurrency", "1"]
    environment: *heritage-env
    volumes: [blobs:/data]
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD-SHELL", "celery -A workers.celery_app inspect ping -d heritage-1@$$HOSTNAME"]  # the worker is PID 1
      interval: 30s
      timeout: 10s
      retries: 3

  worker:
    build: .
    command: ["heritage", "worker", "--queues", "analysis,fabrication,similarity", "--concurrency", "2"]
    environment: *heritage-env
    volumes: [blobs:/data]
    deploy:
      replicas: ${HERITAGE_WORKERS:-2}
    depends_on:
      migrate: {condition: service_completed_successfully}
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD-SHELL", "celery -A workers.celery_app inspect ping -d heritage-1@$$HOSTNAME"]  # the worker is PID 1
      interval: 30s
      timeout: 10s
      retries: 3

networks:
  store:
    internal: true  # no route out, and only its members can reach the triple store

volumes:
  triples:
  triples-restricted:
  triples-public:
  pgdata:
  redisdata:
  blobs:
