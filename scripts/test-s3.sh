#!/usr/bin/env bash
# Start a throwaway S3-compatible server on loopback (moto's server mode, from the dev
# dependencies: tests/conftest.py's s3_endpoint says why moto) for the artifact store's tests,
# and print the line to export: eval "$(scripts/test-s3.sh)". Without it the suite starts one
# in its own process.
set -euo pipefail
cd "$(dirname "$0")/.."
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
log=$(mktemp /tmp/vbt-s3.XXXXXX)
nohup .venv/bin/moto_server -H 127.0.0.1 -p "$port" >"$log" 2>&1 &
python3 - "$port" "$log" <<'PY'
import socket, sys, time
for _ in range(300):
    try:
        socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=1).close()
        break
    except OSError:
        time.sleep(0.1)
else:
    sys.exit(f"the S3 server did not come up: {open(sys.argv[2]).read()}")
PY
echo "export VBT_TEST_S3_ENDPOINT=http://127.0.0.1:$port"
