#!/usr/bin/env bash
# Runs the cargo-fuzz targets in fuzz/ one after the other, each for MINUTES, on one core.
#
#   scripts/fuzz.sh [MINUTES] [TARGET...]
#
# MINUTES defaults to 10; TARGETs default to all of them (`cargo fuzz list`). For each
# target it prints the executions done, the speed, the working corpus' size and the crash,
# timeout, OOM or leak artifacts found; it exits 1 when any target found one (or failed to
# build or run), 2 on a usage or setup error.
#
# Layout: fuzz/seeds/<target>/ are the committed seeds (read, never written); the corpus
# libFuzzer grows lives in fuzz/corpus/<target>/, artifacts in fuzz/artifacts/<target>/,
# full logs in fuzz/logs/ (all three ignored by git). Reproduce an artifact with
#   cargo +nightly fuzz run TARGET fuzz/artifacts/TARGET/crash-…
# and minimise it with
#   cargo +nightly fuzz tmin TARGET fuzz/artifacts/TARGET/crash-…
#
# One process, one thread per target (libFuzzer's default without -jobs/-workers), so one
# core stays free. Builds use FUZZ_BUILD_JOBS cargo jobs (default 1) and fuzz/target/, not
# the main target directory. Environment knobs:
#   FUZZ_SANITIZER   address (default) | none | …   (`cargo fuzz run -s`)
#   FUZZ_BUILD_JOBS  cargo build jobs (default 1)
#   FUZZ_VERBOSE=1   stream libFuzzer's whole output, not only its progress lines
#   FUZZ_ARGS        extra libFuzzer flags, e.g. "-use_value_profile=1"
#   URDFKIN_FUZZ_STACK_KIB  stack of the thread the targets run on (default 2048, as the server's threads)
#   URDFKIN_FUZZ_SKIP       byte strings separated by '|': inputs holding one are skipped (to fuzz
#                           past a known finding, e.g. 'xmlns:xmlns')
set -uo pipefail

usage() {
    sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'
}

MINUTES=10
if [[ $# -gt 0 && ( $1 == -h || $1 == --help ) ]]; then
    usage
    exit 0
fi
if [[ $# -gt 0 && $1 =~ ^[0-9]+$ ]]; then
    MINUTES=$1
    shift
elif [[ $# -gt 0 && $1 =~ ^[0-9] ]]; then
    echo "fuzz.sh: MINUTES must be a whole number, got '$1'" >&2
    exit 2
fi
if [[ $MINUTES -lt 1 ]]; then
    echo "fuzz.sh: MINUTES must be at least 1" >&2
    exit 2
fi

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
FUZZ="$ROOT/fuzz"
cd "$ROOT" || exit 2

if ! command -v cargo >/dev/null 2>&1; then
    echo "fuzz.sh: cargo not found; install Rust with rustup (https://rustup.rs), then: rustup toolchain install nightly" >&2
    exit 2
fi
if ! cargo +nightly --version >/dev/null 2>&1; then
    echo "fuzz.sh: the nightly toolchain is missing (cargo-fuzz needs it for the sanitizers); install it with:" >&2
    echo "    rustup toolchain install nightly" >&2
    exit 2
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz.sh: installing cargo-fuzz (cargo install cargo-fuzz --locked)" >&2
    if ! cargo install cargo-fuzz --locked; then
        echo "fuzz.sh: could not install cargo-fuzz" >&2
        exit 2
    fi
fi

mapfile -t ALL < <(cargo +nightly fuzz list 2>/dev/null)
if [[ ${#ALL[@]} -eq 0 ]]; then
    echo "fuzz.sh: no fuzz targets found in $FUZZ" >&2
    exit 2
fi
TARGETS=("$@")
[[ ${#TARGETS[@]} -eq 0 ]] && TARGETS=("${ALL[@]}")
for t in "${TARGETS[@]}"; do
    if ! printf '%s\n' "${ALL[@]}" | grep -x -- "$t" >/dev/null; then
        echo "fuzz.sh: unknown target '$t'; the targets are: ${ALL[*]}" >&2
        exit 2
    fi
done

# Per target: the longest input, the dictionary and the seeds.
max_len() {
    case $1 in
        upload_urdf | prescan) echo 262144 ;; # a quarter of --max-urdf-bytes; real URDFs are <= ~200 KB
        *) echo 65536 ;;
    esac
}
dict() {
    case $1 in
        upload_urdf | prescan) echo "$FUZZ/dicts/urdf.dict" ;;
        *) echo "$FUZZ/dicts/json.dict" ;;
    esac
}
seeds() {
    case $1 in
        prescan) echo "$FUZZ/seeds/upload_urdf" ;;
        *) echo "$FUZZ/seeds/$1" ;;
    esac
}

SANITIZER=${FUZZ_SANITIZER:-address}
export CARGO_BUILD_JOBS=${FUZZ_BUILD_JOBS:-1}
mkdir -p "$FUZZ/logs"

echo "fuzz.sh: building ${TARGETS[*]} (sanitizer $SANITIZER, debug assertions on, $CARGO_BUILD_JOBS build job(s))"
for t in "${TARGETS[@]}"; do
    if ! cargo +nightly fuzz build -s "$SANITIZER" --debug-assertions "$t"; then
        echo "fuzz.sh: $t does not build" >&2
        exit 1
    fi
done

artifacts_of() {
    find "$FUZZ/artifacts/$1" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' -o -name 'leak-*' \) 2>/dev/null | sort
}

stat_of() { # stat name, log file
    grep -a "^stat::$1:" "$2" | tail -n 1 | awk '{print $2}'
}

FAILED=0
SUMMARY=()
for t in "${TARGETS[@]}"; do
    corpus="$FUZZ/corpus/$t"
    mkdir -p "$corpus" "$FUZZ/artifacts/$t"
    log="$FUZZ/logs/$t-$(date +%Y%m%d-%H%M%S).log"
    before=$(artifacts_of "$t")
    seed_dir=$(seeds "$t")
    corpora=("$corpus")
    [[ -d $seed_dir ]] && corpora+=("$seed_dir")
    # shellcheck disable=SC2206 # FUZZ_ARGS is a list of flags
    extra=(${FUZZ_ARGS:-})
    echo
    echo "=== $t: $MINUTES min, log $log"
    started=$(date +%s)
    if [[ ${FUZZ_VERBOSE:-0} == 1 ]]; then
        filter=(cat)
    else
        filter=(grep -a --line-buffered -E 'pulse|DONE|INITED|ERROR|SUMMARY|Test unit written|Base64|panicked|deadly signal|ALARM|out-of-memory|==[0-9]+==')
    fi
    : >"$log" # before `tail -f` opens it
    cargo +nightly fuzz run -s "$SANITIZER" --debug-assertions "$t" "${corpora[@]}" -- \
        -max_total_time=$((MINUTES * 60)) \
        -rss_limit_mb=2048 \
        -max_len="$(max_len "$t")" \
        -timeout=5 \
        -dict="$(dict "$t")" \
        -print_final_stats=1 \
        -artifact_prefix="$FUZZ/artifacts/$t/" \
        "${extra[@]}" >>"$log" 2>&1 &
    pid=$!
    tail -n +1 -f --pid="$pid" "$log" 2>/dev/null | "${filter[@]}"
    wait "$pid"
    rc=$?
    elapsed=$(($(date +%s) - started))
    after=$(artifacts_of "$t")
    new=$(comm -13 <(printf '%s\n' "$before" | sed '/^$/d') <(printf '%s\n' "$after" | sed '/^$/d'))
    execs=$(stat_of number_of_executed_units "$log")
    speed=$(stat_of average_exec_per_sec "$log")
    rss=$(stat_of peak_rss_mb "$log")
    files=$(find "$corpus" -maxdepth 1 -type f | wc -l)
    bytes=$(find "$corpus" -maxdepth 1 -type f -printf '%s\n' | awk '{s += $1} END {printf "%d", (s + 1023) / 1024}')
    line="$t: ${execs:-?} executions in ${elapsed}s (${speed:-?} exec/s), peak RSS ${rss:-?} MB, corpus $files files / ${bytes} KiB"
    if [[ -n $new ]]; then
        FAILED=1
        line+=", FOUND $(printf '%s\n' "$new" | wc -l) artifact(s):"
        while read -r a; do line+=$'\n'"    $a"; done <<<"$new"
    elif [[ $rc -ne 0 ]]; then
        FAILED=1
        line+=", libFuzzer exited $rc without an artifact (see the log)"
    else
        line+=", no crash, timeout or OOM"
    fi
    echo "--- $line"
    SUMMARY+=("$line")
done

echo
echo "=== summary ($MINUTES min per target)"
printf '%s\n' "${SUMMARY[@]}"
if [[ $FAILED -ne 0 ]]; then
    echo "fuzz.sh: findings above: reproduce with 'cargo +nightly fuzz run TARGET ARTIFACT', minimise with 'cargo +nightly fuzz tmin TARGET ARTIFACT'" >&2
fi
exit $FAILED
