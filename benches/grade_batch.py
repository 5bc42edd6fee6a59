#!/usr/bin/env python3
"""End-to-end time of POST /grade with 10,000 IK submissions, against a running server.

    cargo run --release &          # or any urdfkin serve
    python3 benches/grade_batch.py [--url http://127.0.0.1:8080] [--targets 10000] [--runs 8]

Builds the batch the way a grader's would look (each submission the closed form's solutions
for its target, rounded to 5 decimals), asking the server itself for the poses (POST /fk)
and the solutions (POST /ik); `--targets 100` makes 100 students answer the same 100
exercises. Then posts it `--runs` times on fresh connections and prints each time (request
sent to response read), the median and the spread. Standard library only; loopback only.
"""

import argparse
import http.client
import json
import random
import statistics
import time
import urllib.parse


def post(conn, path, body):
    conn.request("POST", path, body, {"content-type": "application/json"})
    response = conn.getresponse()
    data = response.read()
    if response.status != 200:
        raise SystemExit(f"{path}: HTTP {response.status}: {data[:300]!r}")
    return data


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="http://127.0.0.1:8080")
    parser.add_argument("--submissions", type=int, default=10_000)
    parser.add_argument("--targets", type=int, default=10_000)
    parser.add_argument("--runs", type=int, default=8)
    args = parser.parse_args()
    url = urllib.parse.urlparse(args.url)
    connect = lambda: http.client.HTTPConnection(url.hostname, url.port or 80, timeout=60)

    rng = random.Random(7)
    qs = [[rng.uniform(-3, 3) for _ in range(6)] for _ in range(args.targets)]
    conn = connect()
    poses = [p["pose"] for p in json.loads(post(conn, "/fk", json.dumps({"qs": qs})))["poses"]]
    solved = json.loads(post(conn, "/ik", json.dumps({"targets": poses})))["results"]
    submissions = []
    for i in range(args.submissions):
        k = i % args.targets
        submissions.append({
            "id": f"student-{i}",
            "target": [[round(v, 5) for v in row] for row in poses[k]],
            "submitted": [[round(v, 5) for v in s] for s in solved[k]["solutions"]],
        })
    body = json.dumps({"kind": "ik", "submissions": submissions}).encode()

    times = []
    for _ in range(args.runs):
        conn = connect()
        start = time.perf_counter()
        answer = post(conn, "/grade", body)
        times.append(1e3 * (time.perf_counter() - start))
        conn.close()
    results = json.loads(answer)["results"]
    passed = sum(1 for r in results if r.get("pass"))
    print(f"{args.submissions} IK submissions, {args.targets} distinct targets: "
          f"request {len(body) / 1e6:.1f} MB, answer {len(answer) / 1e6:.1f} MB, {passed} pass")
    print("runs (ms): " + " ".join(f"{t:.0f}" for t in times))
    print(f"median {statistics.median(times):.0f} ms, min {min(times):.0f}, max {max(times):.0f}")


if __name__ == "__main__":
    main()
