"""docker-compose.yml as the README's Deploy section describes it: PostgreSQL with a volume
and a healthcheck, MinIO with its bucket made on first start, the api without a worker and
with a healthcheck on /api/health, workers that scale and share no disk, a GPU profile's train
worker, and every VBT_ variable the files set is a setting the app reads. Docker cannot run
here; where `docker compose` exists, it must accept the file, with and without the profile."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from app.settings import Settings

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SETTINGS = {f"VBT_{name.upper()}" for name in Settings.model_fields}


def test_services_are_the_store_the_bucket_the_api_and_scalable_workers():
    services = COMPOSE["services"]
    assert set(services) == {"db", "minio", "bucket", "api", "worker", "gpu-worker"}
    assert services["db"]["image"].startswith("postgres:") and services["db"]["healthcheck"]
    assert any(v.endswith(":/var/lib/postgresql/data") for v in services["db"]["volumes"])
    assert services["minio"]["image"].startswith("minio/minio") and services["minio"]["healthcheck"]
    assert "mc mb --ignore-existing store/vbt" in " ".join(services["bucket"]["entrypoint"])
    assert "--no-worker" in services["api"]["command"]
    assert services["api"]["depends_on"]["bucket"]["condition"] == "service_completed_successfully"
    assert "/api/health" in " ".join(services["api"]["healthcheck"]["test"])
    assert services["worker"]["command"] == ["vbt", "worker"]
    assert "container_name" not in services["worker"] and "ports" not in services["worker"], \
        "a fixed name or port would stop `--scale worker=N`"
    assert services["worker"]["depends_on"]["api"]["condition"] == "service_healthy"
    for name in ("api", "worker", "gpu-worker"):  # one store and one bucket for all, no shared disk
        env = services[name]["environment"]
        assert env["VBT_DATABASE_URL"].startswith("postgresql+psycopg://") and "@db:" in env["VBT_DATABASE_URL"]
        assert env["VBT_ARTIFACTS_URL"].startswith("s3://vbt/") and env["VBT_ARTIFACTS_ENDPOINT"] == "http://minio:9000"
    mounted = [v.split(":")[0] for s in services.values() for v in s.get("volumes", [])]
    assert len(mounted) == len(set(mounted)), "no volume is shared between services"
    assert "volumes" not in services["worker"], "a worker's /data is its own cache"


def test_the_gpu_profile_runs_a_train_worker_on_a_cuda_build_with_the_gpu_reserved():
    gpu = COMPOSE["services"]["gpu-worker"]
    assert gpu["profiles"] == ["gpu"] and gpu["environment"]["VBT_WORKER_KINDS"] == "train"
    assert gpu["build"]["args"]["JAX"].startswith("jax[cuda")
    assert gpu["deploy"]["resources"]["reservations"]["devices"] == [
        {"driver": "nvidia", "count": 1, "capabilities": ["gpu"]}]
    assert "profiles" not in COMPOSE["services"]["worker"], "the CPU workers start without a profile"


def test_every_variable_the_files_set_is_a_setting():
    compose_vars = {k for s in COMPOSE["services"].values() for k in s.get("environment", {}) if k.startswith("VBT_")}
    example = {line.split("=", 1)[0] for line in (ROOT / ".env.example").read_text().splitlines()
               if line and not line.startswith("#")}
    referenced = set(re.findall(r"\$\{(VBT_[A-Z_]+)", (ROOT / "docker-compose.yml").read_text()))
    assert compose_vars and example
    assert compose_vars - SETTINGS == set()
    assert {v for v in example | referenced if v.startswith("VBT_")} - SETTINGS == set()
    referenced |= set(re.findall(r"\$\{([A-Z_]+)", (ROOT / "docker-compose.yml").read_text()))
    assert example >= referenced | {"POSTGRES_PASSWORD", "MINIO_ROOT_PASSWORD"}, \
        ".env.example names every variable the file reads"


def test_the_image_installs_the_postgres_driver_and_runs_from_the_repository():
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "pip install --no-cache-dir -e '.[postgres]'" in dockerfile  # static/ and migrations/ beside the code
    assert 'ARG JAX=""' in dockerfile and 'pip install --no-cache-dir "$JAX"' in dockerfile  # the GPU build
    for path in ("vbt_core", "app", "migrations", "alembic.ini", "static"):
        assert f"COPY {path} " in dockerfile and (ROOT / path).exists()


@pytest.mark.skipif(shutil.which("docker") is None or subprocess.run(
    ["docker", "compose", "version"], capture_output=True).returncode != 0, reason="docker compose is not installed")
@pytest.mark.parametrize("profile", [[], ["--profile", "gpu"]])
def test_docker_compose_accepts_the_file(tmp_path, profile):
    result = subprocess.run(["docker", "compose", "-f", str(ROOT / "docker-compose.yml"), *profile, "config", "--quiet"],
                            env={"POSTGRES_PASSWORD": "x", "MINIO_ROOT_PASSWORD": "y",
                                 "PATH": "/usr/bin:/bin:/usr/local/bin"}, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
