# Everything starts from nothing: `make test` (or `make serve`) builds .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup serve test bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/install-system-deps.sh
	./scripts/install-system-deps.sh
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

serve: $(STAMP)
	$(BIN)/vbt serve

# The whole suite on SQLite; then, where VBT_TEST_POSTGRES_URL names a throwaway server
# (scripts/test-postgres.sh, as .ci/run starts it), the store's tests once more on PostgreSQL:
# tests/app, where every query, lock and migration runs (tests/core has no store; the pages of
# tests/browser call the same API). Both passes share one JAX compilation cache, so what one
# process compiled (the tests, a worker, a CLI run) the next loads. Times: docs/testing.md.
test: $(STAMP)
	@export JAX_COMPILATION_CACHE_DIR="$$(mktemp -d)" JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0.1; \
	$(BIN)/pytest -q && if [ -n "$$VBT_TEST_POSTGRES_URL" ]; then VBT_TEST_STORE=postgresql $(BIN)/pytest -q tests/app; fi; \
	status=$$?; rm -rf "$$JAX_COMPILATION_CACHE_DIR"; exit $$status

bench: $(STAMP)
	$(BIN)/vbt bench sim

clean:
	rm -rf $(VENV) *.egg-info
