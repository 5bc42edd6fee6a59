"""Collects criterion's medians of one peers run (`collect ROUND_FILE`) and prints, over all
rounds, each urdfkin function's time as a ratio to every peer in the same group (`report
ROUND_FILE...`): the median ratio and its spread (lowest–highest over the rounds)."""
import glob
import json
import os
import statistics
import sys

CRITERION = os.path.join(os.path.dirname(os.path.abspath(__file__)), "target", "criterion")


def collect(out):
    medians = {}
    for path in glob.glob(os.path.join(CRITERION, "**", "new", "benchmark.json"), recursive=True):
        with open(path) as f:
            bench = json.load(f)
        with open(os.path.join(os.path.dirname(path), "estimates.json")) as f:
            medians[bench["full_id"]] = json.load(f)["median"]["point_estimate"]
    with open(out, "w") as f:
        json.dump(medians, f)


def report(rounds):
    runs = []
    for path in rounds:
        with open(path) as f:
            runs.append(json.load(f))
    ids = sorted(set().union(*runs))
    # A benchmark id is group/[case/]who; ratios pair urdfkin's functions with the others of the same case.
    cases = {}
    for full in ids:
        case, _, who = full.rpartition("/")
        cases.setdefault(case, []).append(who)
    print(f"{'case':<32} {'urdfkin':<14} {'peer':<18} {'ours ns':>9} {'peer ns':>9} {'ratio':>6}  spread ({len(runs)} runs)")
    for case, names in cases.items():
        for ours in (n for n in names if n.startswith("urdfkin")):
            for peer in (n for n in names if not n.startswith("urdfkin")):
                a, b = f"{case}/{ours}", f"{case}/{peer}"
                pairs = [(r[a], r[b]) for r in runs if a in r and b in r]
                if not pairs:
                    continue
                ratios = [x / y for x, y in pairs]
                print(
                    f"{case:<32} {ours:<14} {peer:<18} {statistics.median(x for x, _ in pairs):>9.1f} "
                    f"{statistics.median(y for _, y in pairs):>9.1f} {statistics.median(ratios):>6.2f}  "
                    f"{min(ratios):.2f}–{max(ratios):.2f}"
                )


if __name__ == "__main__":
    {"collect": lambda: collect(sys.argv[2]), "report": lambda: report(sys.argv[2:])}[sys.argv[1]]()
