#!/usr/bin/env bash
# Instructions the release server executes per request, counted by valgrind's callgrind over
# all its threads (the access log's included): a figure that the host's speed does not move,
# where requests/s and CPU time vary by tens of percent between runs on a shared machine.
#
#   scripts/instructions.sh [REQUESTS] [BINARY...]   (default 1000, target/release/urdfkin)
#
# Needs valgrind (apt-get install valgrind). For each binary, prints the instructions per
# GET /healthz, POST /fk and POST /ik (the bodies of scripts/load.sh, one keep-alive
# connection), counted over REQUESTS requests after 200 uncounted ones (callgrind's
# instrumentation is switched on for those only, with callgrind_control); then per
# 10,000-target IK batch, with details, over 2 batches after 1. Start-up is never counted:
# it has a clock calibration that loops for a fixed time, so for more instructions the
# slower the run, which made a difference of two runs vary by ±3k per request. Repeat runs
# now agree within about 0.5%. It counts instructions in user space only: the kernel's
# share of a request (about half of it over loopback) is not in it, nor are cache misses.
set -euo pipefail
cd "$(dirname "$0")/.."

REQUESTS="${1:-1000}"
shift || true
command -v valgrind >/dev/null || { echo "error: valgrind is not installed (apt-get install valgrind)" >&2; exit 1; }
BINARIES=("$@")
if [ "${#BINARIES[@]}" -eq 0 ]; then
  [ -x target/release/urdfkin ] || cargo build --release --bin urdfkin
  BINARIES=(target/release/urdfkin)
fi
DIR=target/instructions
rm -rf "$DIR" && mkdir -p "$DIR"

# The client: COUNT requests on one keep-alive connection; a non-200 answer ends the script.
cat >"$DIR/client.py" <<'PY'
import http.client, sys
port, path, body, count = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
data = None if body == "-" else open(body, "rb").read()
connection = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
for _ in range(count):
    if data is None:
        connection.request("GET", path)
    else:
        connection.request("POST", path, body=data, headers={"content-type": "application/json"})
    answer = connection.getresponse()
    payload = answer.read()
    if answer.status != 200:
        sys.exit(f"{path} answered {answer.status}: {payload[:300]!r}")
PY

# A free loopback port.
port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

# Waits up to a minute (valgrind starts slowly) for a server to accept on port $1.
wait_for() {
  for _ in $(seq 1 600); do
    python3 -c "import socket; socket.create_connection(('127.0.0.1', $1))" 2>/dev/null && return 0
    sleep 0.1
  done
  echo "error: no server on port $1 (see $DIR/server.log)" >&2
  return 1
}

# count BINARY PATH BODY WARM REQUESTS → instructions of REQUESTS requests after WARM
# uncounted ones
count() {
  local binary=$1 path=$2 body=$3 warm=$4 requests=$5 p
  p=$(port)
  rm -rf "$DIR/data" && mkdir -p "$DIR/data"
  URDFKIN_UPLOAD_TOKEN="instructions-upload-token-$(od -An -N8 -tx1 /dev/urandom | tr -d ' \n')" \
    valgrind --tool=callgrind --instr-atstart=no --callgrind-out-file="$DIR/callgrind.out" "$binary" \
    --addr "127.0.0.1:$p" --data-dir "$DIR/data" --batches-per-minute 0 --log-format json \
    >"$DIR/server.log" 2>"$DIR/valgrind.log" &
  local pid=$!
  wait_for "$p"
  python3 "$DIR/client.py" "$p" "$path" "$body" "$warm" || { kill "$pid"; exit 1; }
  callgrind_control --instr=on "$pid" >/dev/null 2>&1 || { kill "$pid"; echo "error: callgrind_control failed" >&2; exit 1; }
  python3 "$DIR/client.py" "$p" "$path" "$body" "$requests" || { kill "$pid"; exit 1; }
  callgrind_control --instr=off "$pid" >/dev/null 2>&1 || { kill "$pid"; echo "error: callgrind_control failed" >&2; exit 1; }
  kill -INT "$pid"
  wait "$pid" 2>/dev/null || true
  sed -n 's/.*Collected : \([0-9]*\).*/\1/p' "$DIR/valgrind.log"
}

# The bodies of scripts/load.sh; the IK batch's poses are asked of the first binary, run
# without valgrind.
p=$(port)
rm -rf "$DIR/data" && mkdir -p "$DIR/data"
"${BINARIES[0]}" --addr "127.0.0.1:$p" --data-dir "$DIR/data" >"$DIR/server.log" 2>&1 &
pid=$!
wait_for "$p"
# shellcheck source=scripts/load/bodies.sh
. scripts/load/bodies.sh
write_bodies "$DIR" "http://127.0.0.1:$p"
kill "$pid" && wait "$pid" 2>/dev/null || true

printf '%-28s %12s %12s %12s %16s\n' binary "GET /healthz" "POST /fk" "POST /ik" "IK batch (10k)"
for binary in "${BINARIES[@]}"; do
  row=()
  for endpoint in healthz fk ik; do
    body="$DIR/$endpoint.json"
    [ "$endpoint" = healthz ] && body=-
    row+=($(($(count "$binary" "/$endpoint" "$body" 200 "$REQUESTS") / REQUESTS)))
  done
  batch=$(count "$binary" /ik "$DIR/ik_batch.json" 1 2)
  printf '%-28s %12s %12s %12s %16s\n' "$(basename "$binary")" "${row[0]}" "${row[1]}" "${row[2]}" "$((batch / 2))"
done
