#!/usr/bin/env bash
# Benchmarks urdfkin's closed-form IK against ik-geo and rs-opw-kinematics in one run, so the ratio is
# measured on the same machine. ik-geo builds nlopt, which needs cmake: install it if missing.
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v cmake >/dev/null; then
  echo "installing cmake (needed by nlopt, a dependency of ik-geo)"
  if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq cmake; else sudo apt-get update -qq && sudo apt-get install -y -qq cmake; fi
fi
cargo bench --bench peers "$@"
