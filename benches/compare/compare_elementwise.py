"""The memory-bound kernels on 16 MiB f32 tensors, ours against PyTorch, in alternating rounds
(ours, PyTorch, ours, ...); prints the markdown table of benches/README.md ("## elementwise").

    /tmp/torch-venv/bin/python benches/compare/compare_elementwise.py [--rounds 3]

Ours: `cargo bench --bench elementwise -- interleaved`, which times each op alternating with
a parallel 16 MiB copy. PyTorch: the same ops on the same shapes (4096 x 1024, operands
uniform in [-1, 1] and, for log and powf, [0.5, 1.5]), 2 threads, each timed alternating with
`dst.copy_(a)` in this process, median of 100 after 3 warm-ups. Throughput counts the bytes an
op must move (inputs read once, output written once), so each side's "of copy" column is its
op's speed over its own copy's, measured beside it; the table gives the median over rounds.
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import time

import torch

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
THREADS = 2
ROWS, COLS = 4096, 1024
MIB16 = ROWS * COLS * 4


def torch_cases(a, b, row):
    """(name as in benches/elementwise.rs, bytes moved in units of 16 MiB, op)"""
    return [
        ("add", 3, lambda: a + b),
        ("mul_broadcast_row", 2, lambda: a * row),
        ("exp", 2, lambda: a.exp()),
        ("relu", 2, lambda: a.relu()),
        ("sigmoid", 2, lambda: a.sigmoid()),
        ("log", 2, lambda: b.log()),
        ("tanh", 2, lambda: a.tanh()),
        ("powf", 2, lambda: b.pow(1.5)),
        ("sum_all", 1, lambda: a.sum()),
        ("sum_last_axis", 1, lambda: a.sum(-1)),
        ("sum_first_axis", 1, lambda: a.sum(0)),
        ("max_last_axis", 1, lambda: a.max(-1).values),
        ("softmax_last_axis", 2, lambda: a.softmax(-1)),
        ("transpose", 2, lambda: a.t().contiguous()),
        ("narrow_cols", 1, lambda: a[:, : COLS // 2].contiguous()),
        ("pad", 2, lambda: torch.nn.functional.pad(a, (1, 1, 1, 1))),
    ]


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def torch_round():
    """{name: (op GB/s, copy GB/s)} for PyTorch."""
    torch.manual_seed(0)
    a = torch.empty(ROWS, COLS).uniform_(-1, 1)
    b = torch.empty(ROWS, COLS).uniform_(0.5, 1.5)
    row = torch.empty(1, COLS).uniform_(0.5, 1.5)
    dst = torch.empty_like(a)
    out = {}
    for name, units, op in torch_cases(a, b, row):
        ours, ref = [], []
        for r in range(103):
            x = timed(op)
            y = timed(lambda: dst.copy_(a))
            if r >= 3:
                ours.append(x)
                ref.append(y)
        t, tc = statistics.median(ours), statistics.median(ref)
        out[name] = (units * MIB16 / t / 1e9, 2 * MIB16 / tc / 1e9)
    return out


LINE = re.compile(r"interleaved (\S+): [\d.]+ ms, ([\d.]+) GB/s; copy ([\d.]+) GB/s")


def our_round():
    """{name: (op GB/s, copy GB/s)} for ours, from the interleaved bench."""
    run = subprocess.run(
        ["cargo", "bench", "--bench", "elementwise", "--", "interleaved"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )
    found = {m[1]: (float(m[2]), float(m[3])) for m in LINE.finditer(run.stdout)}
    if not found:
        sys.exit("no 'interleaved' lines in the bench output:\n" + run.stdout + run.stderr)
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(THREADS)
    ours, theirs = [], []
    for r in range(args.rounds):
        print(f"round {r + 1}/{args.rounds}: ours", file=sys.stderr)
        ours.append(our_round())
        print(f"round {r + 1}/{args.rounds}: PyTorch", file=sys.stderr)
        theirs.append(torch_round())
    med = lambda rounds, name, i: statistics.median(x[name][i] for x in rounds)
    print(f"f32 4096x1024 (16 MiB), {THREADS} threads, median of {args.rounds} alternating rounds")
    print()
    print("| op | ours GB/s | ours of copy | PyTorch GB/s | PyTorch of copy | ours / PyTorch speed |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in ours[0]:
        o, oc = med(ours, name, 0), med(ours, name, 1)
        t, tc = med(theirs, name, 0), med(theirs, name, 1)
        print(f"| {name} | {o:.1f} | {o / oc:.2f} | {t:.1f} | {t / tc:.2f} | {o / t:.2f} |")


if __name__ == "__main__":
    main()
