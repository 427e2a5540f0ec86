# VBT Studio for docker-compose.yml: one image for the api and the workers.
FROM python:3.11-slim-bookworm

# Mesa for MuJoCo's headless rendering (EGL, OSMesa), as scripts/install-system-deps.sh installs
# on a Debian machine (Chromium is only for the browser tests, not needed here); PostgreSQL's
# client tools for `vbt backup` and `vbt restore` (pg_dump, pg_restore).
RUN apt-get update -qq \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
       libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 postgresql-client \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY vbt_core ./vbt_core
COPY app ./app
COPY migrations ./migrations
COPY alembic.ini ./
COPY static ./static
COPY bench ./bench
# Editable: the app reads static/ and migrations/ beside its code, from /app. JAX is the CPU
# build unless the JAX build argument names another (docker-compose.yml's gpu-worker:
# jax[cuda12], which brings CUDA's libraries as wheels; the host needs only the driver).
ARG JAX=""
RUN pip install --no-cache-dir -e '.[postgres]' \
    && if [ -n "$JAX" ]; then pip install --no-cache-dir "$JAX"; fi

ENV VBT_DATA_DIR=/data
VOLUME /data
EXPOSE 8000 8080
CMD ["vbt", "serve", "--host", "0.0.0.0"]
