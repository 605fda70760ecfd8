"""The forward+backward of the dynamic filters and the random walk, ours against PyTorch, in
alternating rounds (ours, PyTorch, ours, ...), so that the shared machine's noise falls on
both; prints a markdown table for benches/README.md ("## dynamic filters and random walk").

    /tmp/torch-venv/bin/python benches/compare/compare_dynamic.py [--rounds 3]

Ours: `cargo bench --bench dynamic_filter` and `--bench random_walk` restricted to the cases
below (criterion's middle estimate). PyTorch: the formulations of dynamic_ops.py, timed as
there (median of >= 10 calls after 3 warm-ups), in this process. Both sides do the same work:
the forward, then backward from the output with a fixed random output gradient (our
`Tape::backward_with`, PyTorch's `y.backward(g)`). The table gives, per case, the median over
the rounds of each round's figure.
"""

import argparse
import os
import re
import statistics
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import dynamic_ops  # noqa: E402
import torch  # noqa: E402

# (our bench, our criterion id, PyTorch case of dynamic_ops.py, target speed-up)
CASES = [
    ("dynamic_filter", "local_conv2d/fwd+bwd/C16_180x320", "local_conv2d C16_180x320", 3.0),
    ("dynamic_filter", "local_conv2d/fwd+bwd/C32_90x160", "local_conv2d C32_90x160", 3.0),
    ("dynamic_filter", "local_conv2d/fwd+bwd/C64_45x80", "local_conv2d C64_45x80", 3.0),
    ("dynamic_filter", "local_conv2d/fwd+bwd/C64_23x40", "local_conv2d C64_23x40", 3.0),
    ("dynamic_filter", "dynamic_filter_peer/C64_64x64_k3_Cout64/fwd+bwd",
     "dyn filter bcast C64_64x64_k3_Cout64", 3.0),
    ("random_walk", "random_walk/module_d8_c64_n3680/full/fwd+bwd",
     "random_walk module d8_c64_n3680", 1.5),
    ("random_walk", "random_walk/paper_C64_n4096/full/fwd+bwd", "random_walk paper C64_n4096", 1.5),
]

UNITS = {"ns": 1e-6, "µs": 1e-3, "us": 1e-3, "ms": 1.0, "s": 1e3}


def ours():
    """Our criterion middle estimates in ms, by criterion id."""
    got = {}
    for bench in sorted({c[0] for c in CASES}):
        ids = [c[1] for c in CASES if c[0] == bench]
        pattern = "^(" + "|".join(re.escape(i) for i in ids) + ")$"
        cmd = ["cargo", "bench", "--bench", bench, "--", "--noplot", pattern]
        out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
        name = None
        for line in out.splitlines():
            line = line.strip()
            if line in ids:
                name = line
            m = re.search(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]", line)
            if m:
                key = name or (line.split("time:")[0].strip())
                got[key] = float(m.group(1)) * UNITS[m.group(2)]
                name = None
    missing = [c[1] for c in CASES if c[1] not in got]
    if missing:
        sys.exit(f"no criterion figure for {missing}:\n{out}")
    return got


def theirs():
    cases = dict(dynamic_ops.cases())
    got = {}
    for _, _, name, _ in CASES:
        fn, xs = cases[name]()
        with torch.no_grad():
            g = torch.randn_like(fn(*xs))
        leaves = [x.clone().requires_grad_(True) for x in xs]

        def fwd_bwd():
            for leaf in leaves:
                leaf.grad = None
            fn(*leaves).backward(g)

        got[name] = dynamic_ops.timed(fwd_bwd)[0]
    return got


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    rounds_ours, rounds_theirs = [], []
    for r in range(args.rounds):
        rounds_ours.append(ours())
        rounds_theirs.append(theirs())
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    print("| case | ours fwd+bwd ms | PyTorch fwd+bwd ms | faster | target |")
    print("|---|---|---|---|---|")
    for _, cid, name, target in CASES:
        a = statistics.median(o[cid] for o in rounds_ours)
        b = statistics.median(t[name] for t in rounds_theirs)
        print(f"| {name} | {a:.2f} | {b:.2f} | {b / a:.1f}x | {target}x |")


if __name__ == "__main__":
    main()
