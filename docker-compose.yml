# VBT Studio past one machine: PostgreSQL, the API (pages, REST, cockpit) and any number of
# workers, all configured by the same VBT_ variables (app/settings.py).
#
#   cp .env.example .env            # then set POSTGRES_PASSWORD
#   docker compose up --build --scale worker=4
#
# The api's first start migrates the database and prints the admin token once
# (`docker compose logs api`); it is also kept in the data volume, mode 0600.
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

  api:
    build: .
    command: ["vbt", "serve", "--no-worker", "--host", "0.0.0.0"]
    environment:
      VBT_DATABASE_URL: postgresql+psycopg://vbt:${POSTGRES_PASSWORD}@db:5432/vbt
      VBT_DATA_DIR: /data
      VBT_WORKER_TIMEOUT_S: ${VBT_WORKER_TIMEOUT_S:-30}
    volumes:
      - data:/data
    ports:
      - "${VBT_API_PORT:-8000}:8000"
      - "${VBT_COCKPIT_PORT:-8080}:8080"
    depends_on:
      db:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 12

  worker:
    build: .
    command: ["vbt", "worker"]
    environment:
      VBT_DATABASE_URL: postgresql+psycopg://vbt:${POSTGRES_PASSWORD}@db:5432/vbt
      VBT_DATA_DIR: /data  # checkpoints and exports: shared with the api and the other workers
      VBT_WORKER_KINDS: ${VBT_WORKER_KINDS:-}
      VBT_WORKER_HEARTBEAT_S: ${VBT_WORKER_HEARTBEAT_S:-5}
      VBT_WORKER_TIMEOUT_S: ${VBT_WORKER_TIMEOUT_S:-30}
      VBT_WORKER_MAX_ATTEMPTS: ${VBT_WORKER_MAX_ATTEMPTS:-3}
      VBT_EVALUATE_BATCH: ${VBT_EVALUATE_BATCH:-8}
    volumes:
      - data:/data
    depends_on:
      api:
        condition: service_healthy  # the api has migrated the database

volumes:
  pgdata:
  data:
