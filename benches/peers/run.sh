#!/usr/bin/env bash
# Benchmarks urdfkin against its peers in one run, so each ratio is measured on the same
# machine: forward kinematics against openrr's k and ik-geo, closed-form IK against ik-geo and
# rs-opw-kinematics. ROUNDS (default 3) runs the whole set that many times and prints each
# ratio's median and spread. Extra arguments go to criterion (a filter, --measurement-time …).
# ik-geo builds nlopt, which needs cmake: installed if missing.
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v cmake >/dev/null; then
  echo "installing cmake (needed by nlopt, a dependency of ik-geo)"
  if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq cmake; else sudo apt-get update -qq && sudo apt-get install -y -qq cmake; fi
fi
rounds=${ROUNDS:-3}
[ $# -gt 0 ] || set -- --warm-up-time 1 --measurement-time 3
cargo bench --bench peers --no-run
files=()
for round in $(seq "$rounds"); do
  echo "== round $round of $rounds"
  rm -rf target/criterion
  cargo bench --bench peers -- "$@" 2>&1 | grep -E '^(peers_|UR5|IRB)|time:'
  files+=("target/round-$round.json")
  python3 ratios.py collect "${files[-1]}"
done
python3 ratios.py report "${files[@]}"
