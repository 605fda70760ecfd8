"""PyTorch equivalents of the dynamic-filter and random-walk benches, timed the same way.

Runs on 2 threads in float32. For each op: the forward under no_grad, and forward + backward
(`y.backward(g)` with a fixed random cotangent, gradients for every input), median and fastest
of at least 10 timed calls after 3 warm-ups. Then, per op, the peak resident memory of one
forward + backward measured in a fresh process (VmHWM after resetting it via clear_refs, minus
the resident size once the inputs exist and one warm-up step has run), with glibc's default
heap retention and without it (see NO_RETENTION).

  python3 -m venv /tmp/torch-venv && /tmp/torch-venv/bin/pip install torch numpy
  /tmp/torch-venv/bin/python benches/compare/dynamic_ops.py [--memory-only | --time-only]

Formulations:
  local_conv2d         F.unfold + broadcast multiply + sum (the fast one; einsum is 8x slower)
  dyn filter (peer)    unfold + broadcast-sum for K', then per-pixel K'' broadcast-sum; and the
                       idiomatic unfold + einsum
  random walk          bmm + softmax + bmm (the module: separate Q, K, V; the paper: Q=K=V=F
                       with F' = alpha O + F)
"""

import json
import os
import subprocess
import sys
import time

import torch
import torch.nn.functional as F

torch.set_num_threads(2)
torch.manual_seed(0)


def unfold_mul_sum(x, ks, k=3):
    """local_conv2d: Y[c,p] = sum_t unfold(X)[c,t,p] * Ks[c,t,p]."""
    b, c, h, w = x.shape
    cols = F.unfold(x, k, padding=k // 2).view(b, c, k * k, h * w)
    return (cols * ks.view(b, c, k * k, h * w)).sum(2).view(b, c, h, w)


def dyn_filter_bcast(x, ks, kc):
    """local_conv2d then per-pixel channel mix, both as broadcast multiply + sum."""
    b, c, h, w = x.shape
    y1 = unfold_mul_sum(x, ks).view(b, 1, c, h * w)
    co = kc.shape[1] // c
    return (kc.view(b, co, c, h * w) * y1).sum(2).view(b, co, h, w)


def dyn_filter_einsum(x, ks, kc):
    b, c, h, w = x.shape
    cols = F.unfold(x, 3, padding=1).view(b, c, 9, h * w)
    y1 = torch.einsum("bctp,bctp->bcp", cols, ks.view(b, c, 9, h * w))
    co = kc.shape[1] // c
    return torch.einsum("boip,bip->bop", kc.view(b, co, c, h * w), y1).view(b, co, h, w)


def random_walk(q, k, v):
    a = torch.softmax(torch.bmm(q.transpose(1, 2), k), dim=-1)
    return torch.bmm(v, a.transpose(1, 2))


def paper_walk(f, alpha):
    return alpha * random_walk(f, f, f) + f


def cases():
    """(name, make_inputs) where make_inputs returns (fn, list of input tensors)."""
    out = []
    for c, h, w in [(16, 180, 320), (32, 90, 160), (64, 45, 80), (64, 23, 40)]:
        def make(c=c, h=h, w=w):
            x = torch.randn(1, c, h, w)
            ks = torch.randn(1, 9 * c, h, w) * 0.3
            return unfold_mul_sum, [x, ks]
        out.append((f"local_conv2d C{c}_{h}x{w}", make))
    for name, fn in [("bcast", dyn_filter_bcast), ("einsum", dyn_filter_einsum)]:
        def make(fn=fn):
            x = torch.randn(1, 64, 64, 64)
            return fn, [x, torch.randn(1, 9 * 64, 64, 64), torch.randn(1, 64 * 64, 64, 64)]
        out.append((f"dyn filter {name} C64_64x64_k3_Cout64", make))

    def make_module():
        n = 46 * 80
        return random_walk, [torch.randn(1, 8, n) * 0.6, torch.randn(1, 8, n) * 0.6,
                             torch.randn(1, 64, n)]
    out.append(("random_walk module d8_c64_n3680", make_module))
    for n, scale, tag in [(1024, 64 ** -0.25, "paper"), (4096, 64 ** -0.25, "paper"),
                          (4096, 1.0, "paper UNSCALED")]:
        def make(n=n, scale=scale):
            return paper_walk, [torch.randn(1, 64, n) * scale, torch.tensor([0.5])]
        out.append((f"random_walk {tag} C64_n{n}", make))
    return out


def timed(fn, reps_min=10, budget=1.5, cap=100):
    for _ in range(3):
        fn()
    times = []
    start = time.perf_counter()
    while len(times) < reps_min or (time.perf_counter() - start < budget and len(times) < cap):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return times[len(times) // 2], times[0]


def run_timing():
    rows = []
    for name, make in cases():
        fn, xs = make()
        with torch.no_grad():
            g = torch.randn_like(fn(*xs))

        def fwd():
            with torch.no_grad():
                fn(*xs)

        leaves = [x.clone().requires_grad_(True) for x in xs]

        def fwd_bwd():
            for leaf in leaves:
                leaf.grad = None
            fn(*leaves).backward(g)

        f_med, f_min = timed(fwd)
        b_med, b_min = timed(fwd_bwd)
        rows.append((name, f_med, f_min, b_med, b_min))
        print(f"{name:45s} fwd {f_med:8.2f} ms (min {f_min:8.2f})   "
              f"fwd+bwd {b_med:8.2f} ms (min {b_min:8.2f})", flush=True)
    return rows


def status_kib(field):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise KeyError(field)


def memory_of(index):
    """Peak extra resident memory of one forward + backward of case `index`, in MiB."""
    name, make = cases()[index]
    fn, xs = make()
    leaves = [x.clone().requires_grad_(True) for x in xs]
    with torch.no_grad():
        g = torch.randn_like(fn(*xs))
    fn(*leaves).backward(g)  # warm-up: one-time library allocations are not the op's
    for leaf in leaves:
        leaf.grad = None
    base = status_kib("VmRSS")
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # resets VmHWM to the current RSS
    fn(*leaves).backward(g)
    return name, (status_kib("VmHWM") - base) / 1024


# glibc keeps freed blocks under its (dynamic, up to 32 MiB) mmap threshold in the heap, so a
# second step reuses the first one's pages and its resident growth undercounts what it holds
# live. With a fixed 64 KiB threshold every large block is mapped on allocation and unmapped
# on free: resident growth is then the peak of live large blocks, the measure our counting
# allocator reports for the Rust side.
NO_RETENTION = {"MALLOC_MMAP_THRESHOLD_": "65536", "MALLOC_TRIM_THRESHOLD_": "0"}


def run_memory():
    out = []
    for i in range(len(cases())):
        mibs = []
        for extra in ({}, NO_RETENTION):
            res = subprocess.run([sys.executable, __file__, "--memory-case", str(i)],
                                 capture_output=True, text=True, check=True,
                                 env={**os.environ, **extra})
            name, mib = json.loads(res.stdout.strip().splitlines()[-1])
            mibs.append(mib)
        print(f"peak-memory {name:45s} fwd+bwd {mibs[0]:8.1f} MiB resident growth, "
              f"{mibs[1]:8.1f} MiB live (no heap retention)", flush=True)
        out.append((name, mibs))
    return out


if __name__ == "__main__":
    if "--memory-case" in sys.argv:
        print(json.dumps(memory_of(int(sys.argv[sys.argv.index("--memory-case") + 1]))))
        sys.exit(0)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, pid {os.getpid()}")
    if "--memory-only" not in sys.argv:
        run_timing()
    if "--time-only" not in sys.argv:
        run_memory()
