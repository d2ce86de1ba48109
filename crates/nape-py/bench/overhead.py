"""The Python package's overhead per step, as a fraction of the step time
(docs/embedding.md, "Overhead"):

    python crates/nape-py/bench/overhead.py MODEL.nape [STEPS] --rust-json OVERHEAD.json

Steps the model through `nape` (world.step, then skin_positions(), the fe_nodes views and
body_poses(): what a Python caller reads each frame). Per step, the call's wall time minus
the runtime's own step time (`step_seconds` in the step's report, measured around
`World::step` inside the call) is what Python adds on top of the step; the overhead is that
minus the Rust readout of the same data, taken from the C ABI benchmark's JSON
(`cargo run --release -p nape-capi --example overhead -- MODEL --json OVERHEAD.json`).
"""

import argparse
import json
import time

import nape


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("steps", nargs="?", type=int, default=200)
    ap.add_argument("--rust-json", required=True, help="the JSON written by the nape-capi overhead example")
    args = ap.parse_args()
    with open(args.rust_json) as f:
        rust = json.load(f)
    rust_readout = rust["rust_readout_seconds_median"]

    world = nape.Model.load(args.model).world()
    fe_bodies = range(world.fe_body_count)
    steps, added = [], []
    dt = 1.0 / 60.0
    for _ in range(args.steps):
        t = time.perf_counter()
        report = world.step(dt)
        world.skin_positions()
        for i in fe_bodies:
            world.fe_nodes(i)
        world.body_poses()
        total = time.perf_counter() - t
        steps.append(report["step_seconds"])
        added.append(total - report["step_seconds"])

    def median(v):
        return sorted(v)[len(v) // 2]

    overhead = [a - rust_readout for a in added]
    fraction = sum(overhead) / sum(steps)
    print(f"model: {args.model}; {args.steps} steps at dt = 1/60 s")
    print()
    print("| per step (median) | ms |")
    print("|---|---|")
    print(f"| runtime step (`World::step`, inside the call) | {1e3 * median(steps):.3f} |")
    print(f"| Rust readout (from {args.rust_json}) | {1e3 * rust_readout:.4f} |")
    print(f"| Python: call + readout into numpy | {1e3 * median(added):.4f} |")
    print(f"| Python overhead (Python minus Rust) | {1e3 * median(overhead):.4f} |")
    print()
    print(
        f"Python overhead: {100 * fraction:.3f} % of the step time "
        f"(sum over the steps; median {100 * median(overhead) / median(steps):.3f} %)"
    )


if __name__ == "__main__":
    main()
