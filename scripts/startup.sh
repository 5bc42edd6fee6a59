#!/usr/bin/env bash
# Start-up time and memory of the release server with ROBOTS stored robots.
#
#   scripts/startup.sh [ROBOTS] [ROUNDS]      (default 1000 robots, 3 rounds)
#
# Stores ROBOTS distinct copies of the real URDFs in tests/fixtures (each renamed, so each
# has its own content id) in a data directory, then, per round, starts the server on it and
# times exec to the first 200 of GET /healthz. Prints each round's time, the idle resident
# memory (VmRSS) with no stored robot and with ROBOTS, and the difference per robot.
# Loopback only; bounded by ROUNDS starts.
set -euo pipefail
cd "$(dirname "$0")/.."
ROBOTS="${1:-1000}"
ROUNDS="${2:-3}"
URDFKIN_BIN="${URDFKIN_BIN:-target/release/urdfkin}"
[ -x "$URDFKIN_BIN" ] || cargo build --release --bin urdfkin
DIR=target/startup
rm -rf "$DIR" && mkdir -p "$DIR/empty" "$DIR/full"

python3 - "$DIR/full" "$ROBOTS" <<'PY'
import glob, hashlib, os, re, sys
out, n = sys.argv[1], int(sys.argv[2])
sources = sorted(glob.glob("tests/fixtures/*.urdf"))
texts = [open(p, encoding="utf-8").read() for p in sources]
for i in range(n):
    text = texts[i % len(texts)]
    # A new robot name per copy: distinct bytes, so a distinct content id.
    text = re.sub(r'<robot\s+name="([^"]*)"', lambda m: f'<robot name="{m.group(1)}_{i:05d}"', text, count=1)
    data = text.encode()
    with open(os.path.join(out, hashlib.sha256(data).hexdigest()[:16] + ".urdf"), "wb") as f:
        f.write(data)
print(f"{n} robots from {len(sources)} URDFs ({', '.join(os.path.basename(s) for s in sources)})")
PY

# Starts the server on data directory $1; prints "seconds_to_ready rss_kib" and stops it.
start_once() {
  local data=$1 log="$DIR/server.log"
  : >"$log"
  local t0 t1 addr="" pid
  t0=$(date +%s.%N)
  "$URDFKIN_BIN" --addr 127.0.0.1:0 --data-dir "$data" --max-robots 100000 >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 1 2000); do
    addr=$(sed -n 's/.*listening.*addr[=":]*\([0-9.]*:[0-9]*\).*/\1/p' "$log" | sed -n 1p)
    if [ -n "$addr" ] && curl -fsS -o /dev/null "http://$addr/healthz" 2>/dev/null; then break; fi
    addr=""
    sleep 0.005
  done
  t1=$(date +%s.%N)
  [ -n "$addr" ] || { cat "$log" >&2; kill "$pid"; echo "error: the server did not start" >&2; exit 1; }
  sleep 1 # idle: let start-up's transient buffers go
  local rss
  rss=$(awk '/^VmRSS/ { print $2 }' "/proc/$pid/status")
  kill "$pid"
  wait "$pid" 2>/dev/null || true
  echo "$(echo "$t1 - $t0" | bc -l) $rss"
}

read -r _ empty_rss < <(start_once "$DIR/empty")
printf '%-6s %14s %12s\n' round "ready (ms)" "RSS (MiB)"
for round in $(seq 1 "$ROUNDS"); do
  read -r seconds rss < <(start_once "$DIR/full")
  printf '%-6s %14.0f %12.1f\n' "$round" "$(echo "$seconds * 1000" | bc -l)" "$(echo "$rss / 1024" | bc -l)"
done
printf 'idle RSS with no stored robot: %.1f MiB; with %s: %.1f MiB (%.1f KiB per robot)\n' \
  "$(echo "$empty_rss / 1024" | bc -l)" "$ROBOTS" "$(echo "$rss / 1024" | bc -l)" "$(echo "($rss - $empty_rss) / $ROBOTS" | bc -l)"
