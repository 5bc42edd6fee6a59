#!/usr/bin/env bash
# Pinocchio (C++) against urdfkin on the course cobot's dynamics, one run each, in turn:
# installs Pinocchio's PyPI wheels (which ship its headers and libraries) and Eigen's into a
# virtual environment under target/, builds dynamics.cpp with g++ -O3 (no -march=native: the
# prebuilt libraries fix the ABI) when the source is newer than the binary, runs it,
# then runs `cargo bench --bench dynamics` for the same chain and state.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
venv="$root/target/pinocchio-venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet pin==4.1.0 cmeel-eigen cmeel-urdfdom-headers
fi
prefix=$("$venv/bin/python" -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), "..", "cmeel.prefix"))')
prefix=$(cd "$prefix" && pwd)
bin="$root/target/pinocchio-dynamics"
# Rebuilt when the source is newer than the binary.
[ "$bin" -nt "$here/dynamics.cpp" ] || g++ -O3 -DNDEBUG -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -std=c++17 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 "$here/dynamics.cpp" -o "$bin" \
  -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" -L"$prefix/lib" \
  -lpinocchio_default -lpinocchio_parsers -Wl,-rpath,"$prefix/lib"
"$bin" "$root/src/store/Cobot.urdf"
cd "$root" && cargo bench --bench dynamics -- 'cobot' 2>&1 | grep -E '^dynamics/|time:'
