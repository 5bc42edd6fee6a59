#!/usr/bin/env bash
# HTTP throughput and latency of the release server with every production layer on (tokens,
# metrics, the access log written to a file, limits), driven by wrk on loopback.
#
#   scripts/load.sh [SECONDS] [ROUNDS]      (default 10 s per endpoint, 3 rounds)
#
# Needs wrk (apt-get install wrk). Prints, per round, requests/s, p50 and p99 of GET /healthz,
# POST /fk and POST /ik (single requests, 16 connections, one wrk thread; each endpoint's
# SECONDS in 4 slices taken in turn with the others'), each with its ratio to /healthz in the
# same round and the CPU time per request, user + system, of the server (all its threads,
# from /proc) and of wrk (bash's `time`): wrk shares the cores, so with both busy a ratio
# follows the sum of the two, the kernel's share included, which instruction counts leave
# out; then, per round, the latency of POST /fk and POST /ik at half
# the rate wrk reached on them in that round (benches/rate.rs, an open-loop generator: it
# sends on schedule, so a stall counts in every request it delays); then the end-to-end time
# of a 10,000-configuration FK batch and a 10,000-target IK batch, with and without details
# (median of 15, curl). Bounded: SECONDS × 5 × ROUNDS plus the batches.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_EACH="${1:-10}"
ROUNDS="${2:-3}"
command -v wrk >/dev/null || { echo "error: wrk is not installed (apt-get install wrk)" >&2; exit 1; }
URDFKIN_BIN="${URDFKIN_BIN:-target/release/urdfkin}"
[ -x "$URDFKIN_BIN" ] || cargo build --release --bin urdfkin
DIR=target/load-http
rm -rf "$DIR" && mkdir -p "$DIR/data" && : >"$DIR/server.log"

# The production layers: an upload token (every request passes the auth check), the access
# log at info into a file, metrics, the default limits (batches unlimited per client, so the
# batch timings measure the server rather than its rate limiter).
URDFKIN_UPLOAD_TOKEN="load-test-upload-token-$(od -An -N8 -tx1 /dev/urandom | tr -d ' \n')" \
  "$URDFKIN_BIN" --addr 127.0.0.1:0 --data-dir "$DIR/data" --batches-per-minute 0 \
  --log-format json >"$DIR/server.log" 2>&1 &
PID=$!
trap 'kill "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true' EXIT
ADDR=""
for _ in $(seq 1 200); do
  ADDR=$(sed -n 's/.*"addr":"\([0-9.:]*\)".*listening.*/\1/p; s/.*listening.*"addr":"\([0-9.:]*\)".*/\1/p' "$DIR/server.log" | sed -n 1p)
  [ -n "$ADDR" ] && break
  sleep 0.05
done
[ -n "$ADDR" ] || { cat "$DIR/server.log" >&2; echo "error: the server did not start" >&2; exit 1; }
BASE="http://$ADDR"

# shellcheck source=scripts/load/bodies.sh
. scripts/load/bodies.sh
write_bodies "$DIR" "$BASE"

# The server's CPU time so far, in clock ticks: "user system" (/proc/PID/stat, fields 14 and 15).
server_ticks() { awk '{ print $14, $15 }' "/proc/$PID/stat"; }
TICKS_PER_SECOND=$(getconf CLK_TCK)

# One wrk run of $SLICE s → "requests seconds p50_ms p99_ms server_user_ticks
# server_system_ticks wrk_user_s wrk_system_s": the server's CPU time over the run, and wrk's
run_wrk() {
  local path=$1 body=${2:-}
  local out user0 system0 user1 system1 wrk_user wrk_system
  read -r user0 system0 < <(server_ticks)
  # bash's `time` writes wrk's CPU time to the braces' stderr, after anything wrk wrote there.
  if [ -n "$body" ]; then
    out=$( { TIMEFORMAT='%U %S'; time BODY="$body" wrk -t1 -c16 -d"${SLICE}s" --latency -s scripts/load/post.lua "$BASE$path"; } 2>"$DIR/wrk.cpu")
  else
    out=$( { TIMEFORMAT='%U %S'; time wrk -t1 -c16 -d"${SLICE}s" --latency "$BASE$path"; } 2>"$DIR/wrk.cpu")
  fi
  read -r user1 system1 < <(server_ticks)
  read -r wrk_user wrk_system < <(tail -n 1 "$DIR/wrk.cpu")
  if echo "$out" | grep "Non-2xx" >/dev/null; then
    echo "error: $path answered non-2xx under load:" >&2
    echo "$out" >&2
    exit 1
  fi
  echo "$out" | awk -v user=$((user1 - user0)) -v kernel=$((system1 - system0)) -v wrk_user="$wrk_user" -v wrk_kernel="$wrk_system" '
    function ms(v) { if (v ~ /us$/) return v / 1000; if (v ~ /ms$/) return v + 0; if (v ~ /s$/) return v * 1000; return v }
    function s(v) { if (v ~ /ms$/) return v / 1000; if (v ~ /us$/) return v / 1e6; if (v ~ /m$/) return v * 60; return v + 0 }
    /^ +50%/ { p50 = ms($2) } /^ +99%/ { p99 = ms($2) }
    / requests in / { n = $1; t = s(substr($4, 1, length($4) - 1)) }
    END { printf "%d %.6f %.3f %.3f %d %d %s %s\n", n, t, p50, p99, user, kernel, wrk_user, wrk_kernel }'
}

# An endpoint's share of a round: its slices' requests over their time, the median of their
# p50, the worst of their p99, and the CPU time per request in microseconds, user and system,
# of the server (all its threads) and of wrk. "requests/s p50_ms p99_ms server_user_us
# server_system_us wrk_user_us wrk_system_us"
summarise() {
  # Sorted by p50, so that the middle line's is the median.
  sort -k3,3g | awk -v tick="$TICKS_PER_SECOND" '
    { n += $1; t += $2; p50[NR] = $3; if ($4 > p99) p99 = $4; user += $5; kernel += $6; wrk_user += $7; wrk_kernel += $8 }
    END {
      printf "%.0f %.3f %.3f %.1f %.1f %.1f %.1f\n", n / t, p50[int((NR + 1) / 2)], p99,
        user * 1e6 / tick / n, kernel * 1e6 / tick / n, wrk_user * 1e6 / n, wrk_kernel * 1e6 / n
    }'
}

# Median of 15 requests after 3 untimed ones (the first answers of a size touch fresh memory),
# then the CPU time per request over the 15, in ms: the server's user and system (all its
# threads), and curl's user and system. With both cores busy, a batch's time is about their
# sum over the cores. "median_ms server_user_ms server_system_ms curl_user_ms curl_system_ms"
batch_ms() {
  local path=$1 body=$2 user0 system0 user1 system1 median curl_user curl_system
  for _ in 1 2 3; do
    curl -fsS -o /dev/null "$BASE$path" -H 'content-type: application/json' --data-binary @"$body"
  done
  read -r user0 system0 < <(server_ticks)
  # bash's `time` writes the loop's CPU time (its curls') to the braces' stderr.
  median=$( { TIMEFORMAT='%U %S'; time for _ in $(seq 15); do
    curl -fsS -o /dev/null -w '%{time_total}\n' "$BASE$path" -H 'content-type: application/json' --data-binary @"$body"
  done | sort -n | sed -n 8p; } 2>"$DIR/curl.cpu")
  read -r user1 system1 < <(server_ticks)
  read -r curl_user curl_system < <(tail -n 1 "$DIR/curl.cpu")
  awk -v t="$median" -v u=$((user1 - user0)) -v k=$((system1 - system0)) -v tick="$TICKS_PER_SECOND" \
    -v cu="$curl_user" -v ck="$curl_system" 'BEGIN {
      printf "%.1f ms (CPU per request: server %.1f ms user, %.1f system; curl %.1f user, %.1f system)",
        t * 1000, u * 1000 / tick / 15, k * 1000 / tick / 15, cu * 1000 / 15, ck * 1000 / 15 }'
}

# The open-loop generator, built once (release).
cargo bench -q --bench rate --no-run 2>/dev/null
half_load() {
  local path=$1 rate=$2 body=${3:-}
  # A failure is reported below, with its message, rather than ending the script here.
  cargo bench -q --bench rate -- "$BASE$path" "$rate" "$SECONDS_EACH" $body 2>&1 || true
}

# Each round's SECONDS per endpoint are 4 slices, taken in turn (healthz, fk, ik, healthz, …):
# the host's speed drifts by tens of percent over seconds here, and an endpoint measured
# wholly before another would carry that drift into their ratio.
SLICES=4
SLICE=$(awk -v s="$SECONDS_EACH" -v k="$SLICES" 'BEGIN { v = s / k; if (v < 1) v = 1; printf "%d", v + 0.5 }')
echo "server $URDFKIN_BIN on $ADDR; $SECONDS_EACH s per endpoint in $SLICES slices of $SLICE s taken in turn, $ROUNDS rounds; wrk -t1 -c16"
printf '%-6s %-14s %10s %9s %9s %9s %13s %13s\n' round endpoint "req/s" "p50 ms" "p99 ms" "vs healthz" \
  "server us/req" "wrk us/req"
HALF=()
for round in $(seq 1 "$ROUNDS"); do
  : >"$DIR/healthz.slices" && : >"$DIR/fk.slices" && : >"$DIR/ik.slices"
  for _ in $(seq 1 "$SLICES"); do
    run_wrk /healthz >>"$DIR/healthz.slices"
    run_wrk /fk "$DIR/fk.json" >>"$DIR/fk.slices"
    run_wrk /ik "$DIR/ik.json" >>"$DIR/ik.slices"
  done
  read -r h_rps h_p50 h_p99 h_cpu < <(summarise <"$DIR/healthz.slices")
  read -r f_rps f_p50 f_p99 f_cpu < <(summarise <"$DIR/fk.slices")
  read -r i_rps i_p50 i_p99 i_cpu < <(summarise <"$DIR/ik.slices")
  for row in "GET_/healthz $h_rps $h_p50 $h_p99 $h_cpu" "POST_/fk $f_rps $f_p50 $f_p99 $f_cpu" \
    "POST_/ik $i_rps $i_p50 $i_p99 $i_cpu"; do
    set -- $row
    printf '%-6s %-14s %10s %9s %9s %9.2f %13s %13s\n' "$round" "${1/_/ }" "$2" "$3" "$4" "$(echo "$2 / $h_rps" | bc -l)" \
      "$5 + $6" "$7 + $8"
  done
  f_half=$((f_rps / 2)) i_half=$((i_rps / 2))
  HALF+=("$round POST_/fk $f_half $(half_load /fk "$f_half" "$DIR/fk.json")")
  HALF+=("$round POST_/ik $i_half $(half_load /ik "$i_half" "$DIR/ik.json")")
done
echo "half load, open loop (benches/rate.rs, $SECONDS_EACH s each after 1 s untimed):"
printf '%-6s %-14s %10s %9s %9s %9s %9s\n' round endpoint "rate/s" "p50 ms" "p99 ms" "p99.9 ms" "max ms"
for row in "${HALF[@]}"; do
  set -- $row
  if [ "$#" -ne 9 ]; then
    echo "error: the open-loop run failed: $row" >&2
    exit 1
  fi
  printf '%-6s %-14s %10s %9s %9s %9s %9s\n' "$1" "${2/_/ }" "$5" "$6" "$7" "$8" "$9"
done
echo "batches (median of 15 after 3 untimed, end to end with JSON in and out):"
echo "  POST /fk, 10,000 configurations: $(batch_ms /fk "$DIR/fk_batch.json")"
echo "  POST /ik, 10,000 targets:        $(batch_ms /ik "$DIR/ik_batch.json")"
echo "  the same, \"details\": false:     $(batch_ms /ik "$DIR/ik_batch_lean.json")"
