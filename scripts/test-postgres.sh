#!/usr/bin/env bash
# Start a throwaway PostgreSQL server on loopback for the suite's PostgreSQL pass (each test
# makes its own database on it: tests/conftest.py) and print the line to export: eval "$(scripts/test-postgres.sh)". Installs the server when missing.
set -euo pipefail
if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq >&2
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends postgresql >&2
fi
bin=$(dirname "$(ls /usr/lib/postgresql/*/bin/initdb | sort -V | tail -n 1)")
dir=$(mktemp -d /tmp/vbt-pg.XXXXXX)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
run=()
if [ "$(id -u)" -eq 0 ]; then chown postgres "$dir"; run=(su postgres -s /bin/sh -c); else run=(sh -c); fi
"${run[@]}" "$bin/initdb -D $dir/data -U vbt --auth=trust >/dev/null"
"${run[@]}" "$bin/pg_ctl -D $dir/data -l $dir/log -w -o '-p $port -k $dir -c listen_addresses=127.0.0.1 -c max_connections=400 -c fsync=off' start >/dev/null"
"${run[@]}" "$bin/createdb -h 127.0.0.1 -p $port -U vbt vbt_test"
echo "export VBT_TEST_POSTGRES_URL=postgresql+psycopg://vbt@127.0.0.1:$port/vbt_test"
