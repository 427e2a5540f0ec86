# VBT Studio past one machine: PostgreSQL, MinIO (the artifact store: checkpoints, exports),
# the API (pages, REST, cockpit) and any number of workers, all configured by the same VBT_
# variables (app/settings.py). No two services share a disk: they meet in the database and
# the bucket, and each one's /data is its own cache (the api's also keeps the admin token).
#
#   cp .env.example .env            # then set POSTGRES_PASSWORD and MINIO_ROOT_PASSWORD
#   docker compose up --build --scale worker=4
#   docker compose --profile gpu up --build     # and a `train` worker on this host's GPU
#
# The api's first start migrates the database and prints the admin token once
# (`docker compose logs api`); it is also kept in its volume, mode 0600.
x-store: &store
  VBT_DATABASE_URL: postgresql+psycopg://vbt:${POSTGRES_PASSWORD}@db:5432/vbt
  VBT_DATA_DIR: /data
  VBT_ARTIFACTS_URL: s3://vbt/artifacts
  VBT_ARTIFACTS_ENDPOINT: http://minio:9000
  AWS_ACCESS_KEY_ID: vbt
  AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
  AWS_REGION: us-east-1

x-worker: &worker
  command: ["vbt", "worker"]
  depends_on:
    api:
      condition: service_healthy  # the api has migrated the database

services:
  db:
    image: postgres:16
    environment:
      POSTGRES_USER: vbt
      POSTGRES_DB: vbt
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U vbt -d vbt"]
      interval: 5s
      timeout: 5s
      retries: 10

  minio:
    image: minio/minio
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: vbt
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in .env}
    volumes:
      - artifacts:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 5s
      retries: 10

  bucket:  # makes the bucket on first start, then exits
    image: minio/mc
    entrypoint: ["sh", "-c", "mc alias set store http://minio:9000 vbt \"$$MINIO_ROOT_PASSWORD\" && mc mb --ignore-existing store/vbt"]
    environment:
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD}
    depends_on:
      minio:
        condition: service_healthy

  api:
    build: .
    command: ["vbt", "serve", "--no-worker", "--host", "0.0.0.0"]
    environment:
      <<: *store
      VBT_WORKER_TIMEOUT_S: ${VBT_WORKER_TIMEOUT_S:-30}
      VBT_LINK_SECRET: ${VBT_LINK_SECRET:-}
    volumes:
      - apidata:/data
    ports:
      - "${VBT_API_PORT:-8000}:8000"
      - "${VBT_COCKPIT_PORT:-8080}:8080"
    depends_on:
      db:
        condition: service_healthy
      bucket:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 12

  worker:
    <<: *worker
    build: .
    environment: &worker-env
      <<: *store
      VBT_WORKER_KINDS: ${VBT_WORKER_KINDS:-}
      VBT_WORKER_HEARTBEAT_S: ${VBT_WORKER_HEARTBEAT_S:-5}
      VBT_WORKER_TIMEOUT_S: ${VBT_WORKER_TIMEOUT_S:-30}
      VBT_WORKER_MAX_ATTEMPTS: ${VBT_WORKER_MAX_ATTEMPTS:-3}
      VBT_EVALUATE_BATCH: ${VBT_EVALUATE_BATCH:-8}

  gpu-worker:  # `--profile gpu`: trains on this host's NVIDIA GPU (the NVIDIA container toolkit)
    <<: *worker
    build:
      context: .
      args:
        JAX: jax[cuda12]
    profiles: ["gpu"]
    environment:
      <<: *worker-env
      VBT_WORKER_KINDS: train
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]

volumes:
  pgdata:
  artifacts:
  apidata:
