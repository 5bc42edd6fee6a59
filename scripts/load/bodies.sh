# The request bodies of scripts/load.sh and scripts/instructions.sh (sourced by both, so that
# both measure the same requests).
#
#   write_bodies DIR BASE_URL
#
# Writes into DIR: fk.json and ik.json (a single /fk and /ik), fk_batch.json (10,000
# configurations drawn with a fixed seed), and ik_batch.json and ik_batch_lean.json (their
# poses, asked of the server at BASE_URL, as a 10,000-target batch with and without details).
write_bodies() {
  local dir=$1 base=$2
  printf '%s' '{"q":[0.5,1,-0.8,0.2,-0.4,0.6]}' >"$dir/fk.json"
  printf '%s' '{"target":{"position":[1.0555,0.3742,0.7578],"rpy":[1.3053,-0.9546,1.0897]}}' >"$dir/ik.json"
  python3 - "$dir" <<'PY'
import json, random, sys
d = sys.argv[1]
rng = random.Random(12)
qs = [[round(rng.uniform(-3, 3), 6) for _ in range(6)] for _ in range(10_000)]
json.dump({"qs": qs}, open(f"{d}/fk_batch.json", "w"))
PY
  curl -fsS "$base/fk" -H 'content-type: application/json' --data-binary @"$dir/fk_batch.json" |
    python3 -c '
import json, sys
targets = [p["pose"] for p in json.load(sys.stdin)["poses"]]
json.dump({"targets": targets}, open(sys.argv[1] + "/ik_batch.json", "w"))
json.dump({"targets": targets, "details": False}, open(sys.argv[1] + "/ik_batch_lean.json", "w"))' "$dir"
}
