"""The best of several `horde bench --json` runs, row by row (no dependencies).

    for i in 1 2 3; do horde bench --scale --json > scale$i.json; done
    python3 benches/best_of.py scale1.json scale2.json scale3.json > scale.json

A row is one (what, learner, features, demons, threads, unit). For measured rates
(bandwidth and learner rows) the fastest run's record is kept whole, so its
roofline fraction is the one computed against the bandwidth measured in the
same run, minutes apart from nothing else. The step-shape rows (U, R, G and
the modelled bytes) come from a fixed recorded stream and must agree in every
run; a disagreement is an error. Rows keep the order of the first file.
"""

import json
import sys


def key(r):
    return (r["what"], r["learner"], r["features"], r["demons"], r.get("threads"), r["unit"])


def main(paths):
    if not paths:
        sys.exit("usage: best_of.py RUN.json [RUN.json ...] > BEST.json")
    runs = []
    for p in paths:
        with open(p) as f:
            runs.append(json.load(f))
    order, best = [], {}
    for run in runs:
        for r in run:
            k = key(r)
            if k not in best:
                order.append(k)
                best[k] = r
            elif r["what"] == "step_shape":
                if abs(r["per_second"] - best[k]["per_second"]) > 1e-9 * abs(best[k]["per_second"]):
                    sys.exit(f"step shape {k} differs between runs: "
                             f"{best[k]['per_second']} and {r['per_second']}")
            elif r["per_second"] > best[k]["per_second"]:
                best[k] = r
    json.dump([best[k] for k in order], sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(sys.argv[1:])
