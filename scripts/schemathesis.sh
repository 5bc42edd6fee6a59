#!/usr/bin/env bash
# Schemathesis, every check, against the live OpenAPI document of a freshly started server.
#
#   scripts/schemathesis.sh [MAX_EXAMPLES]      (default 50 per operation)
#
# Installs Schemathesis from PyPI into a virtual environment under target/ (once), starts
# the server binary (URDFKIN_BIN, default the debug build `cargo test` leaves) on a free
# loopback port with a grader token, so that protected operations are exercised too, and
# exits with Schemathesis's status. schemathesis.toml lists the few statuses a schema-valid
# request may still get, and why.
set -euo pipefail
cd "$(dirname "$0")/.."

MAX_EXAMPLES="${1:-50}"
ST_VERSION=4.32.5
ST_VENV=target/schemathesis-venv
if ! "$ST_VENV/bin/schemathesis" --version 2>/dev/null | grep -F "$ST_VERSION" >/dev/null; then
  rm -rf "$ST_VENV"
  python3 -m venv "$ST_VENV"
  "$ST_VENV/bin/pip" install --quiet --disable-pip-version-check "schemathesis==$ST_VERSION"
fi

URDFKIN_BIN="${URDFKIN_BIN:-target/debug/urdfkin}"
[ -x "$URDFKIN_BIN" ] || cargo build --bin urdfkin
ST_DIR=target/schemathesis
rm -rf "$ST_DIR" && mkdir -p "$ST_DIR/data"
ST_TOKEN="schemathesis-grader-$(od -An -N12 -tx1 /dev/urandom | tr -d ' \n')"
URDFKIN_GRADER_TOKEN="$ST_TOKEN" "$URDFKIN_BIN" --addr 127.0.0.1:0 --data-dir "$ST_DIR/data" \
  --uploads-per-minute 0 --batches-per-minute 0 >"$ST_DIR/server.log" 2>&1 &
ST_PID=$!
trap 'kill "$ST_PID" 2>/dev/null || true; wait "$ST_PID" 2>/dev/null || true' EXIT
ST_ADDR=""
for _ in $(seq 1 200); do
  kill -0 "$ST_PID" 2>/dev/null || { cat "$ST_DIR/server.log" >&2; echo "error: the server did not start" >&2; exit 1; }
  ST_ADDR=$(sed -n 's/.*listening.*addr=\([0-9.:]*\).*/\1/p' "$ST_DIR/server.log" | sed -n 1p)
  [ -n "$ST_ADDR" ] && curl -fsS -o /dev/null "http://$ST_ADDR/readyz" && break
  sleep 0.1
done
[ -n "$ST_ADDR" ] || { echo "error: the server never said where it listens" >&2; exit 1; }

st_rc=0
timeout 600 "$ST_VENV/bin/schemathesis" --config-file schemathesis.toml run "http://$ST_ADDR/openapi.json" \
  --checks all \
  --max-examples "$MAX_EXAMPLES" \
  --generation-deterministic \
  --workers 2 \
  --request-timeout 30 \
  --continue-on-failure \
  --header "Authorization: Bearer $ST_TOKEN" \
  --report junit --report-dir "$ST_DIR/report" \
  --no-color || st_rc=$?
if [ "$st_rc" -ne 0 ]; then
  echo "error: schemathesis failed (exit $st_rc); the server's log is $ST_DIR/server.log" >&2
fi
exit "$st_rc"
