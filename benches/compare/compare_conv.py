"""Times the convolution family in our crate and in PyTorch, in alternating rounds, and prints
the markdown table of benches/README.md ("## convolution family").

PyTorch is installed on demand in a venv outside the repository (it is not a dependency):
    python3 -m venv /tmp/torch-venv && /tmp/torch-venv/bin/pip install torch numpy
    /tmp/torch-venv/bin/python benches/compare/compare_conv.py [--rounds 3]
Each round runs `cargo bench --bench conv_compare` (our medians, one JSON line per case) and
then the same cases in PyTorch (2 threads, float32, NCHW); the table gives, per case, the median
over the rounds of each round's median. "fwd" runs without recording (torch.no_grad); "fwd+bwd"
records the op, forms the same loss sum(y * g) in both frameworks (our tape needs a scalar root)
and runs backward to the input and the weights (gamma and beta for batch norm).
`--cap avx2` caps both sides' kernels at AVX2 (isa_cap.py: FOOTPRINTS_MAX_ISA for ours, set
before torch is imported for PyTorch's).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import isa_cap  # noqa: E402

# Before torch loads its libraries: they read their caps from the environment.
CAP = isa_cap.apply_before_torch(sys.argv[1:])

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

torch.set_num_threads(2)


def median_ms(f):
    """3 warm-up calls, then >= 10 and <= 200 timed calls, up to about 1 s (as conv_compare.rs)."""
    for _ in range(3):
        f()
    times = []
    start = time.perf_counter()
    while len(times) < 10 or (len(times) < 200 and time.perf_counter() - start < 1.0):
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def torch_case(c):
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(*c["x"], generator=gen)
    if c["op"] == "bn":
        ch = c["x"][1]
        w, beta = torch.randn(ch, generator=gen), torch.randn(ch, generator=gen)
        f = lambda x, w, beta: F.batch_norm(x, None, None, w, beta, training=True, eps=1e-5)
    else:
        w, beta = torch.randn(*c["w"], generator=gen) * 0.1, None
        s, p, op = c["stride"], c["padding"], c["output_padding"]
        if c["op"] == "conv":
            f = lambda x, w, beta: F.conv2d(x, w, None, stride=s, padding=p)
        else:
            f = lambda x, w, beta: F.conv_transpose2d(x, w, None, stride=s, padding=p, output_padding=op)
    with torch.no_grad():
        g = torch.randn_like(f(x, w, beta))
    leaves = [t.clone().requires_grad_(True) if t is not None else None for t in (x, w, beta)]

    def fwd():
        with torch.no_grad():
            f(x, w, beta)

    def fwd_bwd():
        for t in leaves:
            if t is not None:
                t.grad = None
        (f(*leaves) * g).sum().backward()

    return median_ms(fwd), median_ms(fwd_bwd)


def ours(filter_):
    cmd = ["cargo", "bench", "-q", "--bench", "conv_compare", "--"] + ([filter_] if filter_ else [])
    env = isa_cap.ours_env(CAP)
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--filter", default="")
    isa_cap.add_argument(ap)
    args = ap.parse_args()
    rust, torch_t = {}, {}
    cases = []
    for r in range(args.rounds):
        for c in ours(args.filter):
            if r == 0:
                cases.append(c)
            rust.setdefault(c["name"], []).append((c["fwd_ms"], c["fwd_bwd_ms"]))
        for c in cases:
            torch_t.setdefault(c["name"], []).append(torch_case(c))
        print(f"round {r + 1} of {args.rounds} done", flush=True)
    med = lambda runs, i: statistics.median(run[i] for run in runs)
    print("\n| op, shape | group | ours fwd ms | PyTorch fwd ms | ratio | ours fwd+bwd ms | PyTorch fwd+bwd ms "
          "| ratio | ours fwd GFLOP/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    ratios = []
    for c in cases:
        o, t = rust[c["name"]], torch_t[c["name"]]
        of, tf, ob, tb = med(o, 0), med(t, 0), med(o, 1), med(t, 1)
        ratios.append((ob / tb, c["name"]))
        gf = f"{c['flops'] / of / 1e6:.0f}" if c["flops"] else "-"
        print(f"| {c['name']} | {c['group']} | {of:.2f} | {tf:.2f} | {of / tf:.2f} | {ob:.2f} | {tb:.2f} "
              f"| {ob / tb:.2f} | {gf} |")
    rs = [r for r, _ in ratios]
    print(f"\nfwd+bwd ratio ours/PyTorch: median {statistics.median(rs):.2f}, max {max(rs):.2f} "
          f"({max(ratios)[1]}); {args.rounds} alternating rounds, torch {torch.__version__}; "
          f"cap {args.cap or 'none'} (torch dispatches to {isa_cap.torch_capability(torch)})")


if __name__ == "__main__":
    main()
