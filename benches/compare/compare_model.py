"""One FtFoot training step and one inference, ours against the PyTorch twin of
ftfoot_torch.py, in alternating rounds; prints the markdown table of benches/README.md
("## model step").

    /tmp/torch-venv/bin/python benches/compare/compare_model.py [--size 360x640[,180x320]]
        [--rounds 3] [--seconds 10] [--variant gfl4]

Each round runs `cargo bench --bench model_step -- --size HxW --seconds S` (2 rayon threads;
one JSON line of medians) and then the same step in PyTorch in this process (2 threads,
float32, batch 1): both forwards of the self-supervision, the four losses with the ORFD
weights, backward, AdamW with the reference's two parameter groups, zero_grad. Inference is
one eval-mode forward without gradients. Each side times as model_step.rs does: 2 warm-up calls,
then the median of at least 5 timed calls over S seconds (S / 2 for inference). The table gives
the median over the rounds of each round's median.
`--cap avx2` caps both sides' kernels at AVX2 (isa_cap.py: FOOTPRINTS_MAX_ISA for ours, set
before torch is imported for PyTorch's).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import isa_cap  # noqa: E402

# Before ftfoot_torch imports torch: torch's libraries read their caps from the environment.
CAP = isa_cap.apply_before_torch(sys.argv[1:])

import ftfoot_torch  # noqa: E402

THREADS = 2


def ours(size, seconds, variant):
    cmd = ["cargo", "bench", "--bench", "model_step", "--", "--size", size,
           "--seconds", str(seconds), "--variant", variant]
    env = dict(isa_cap.ours_env(CAP), RAYON_NUM_THREADS=str(THREADS))
    out = subprocess.run(cmd, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        sys.exit(f"no JSON line from {' '.join(cmd)}:\n{out.stdout}\n{out.stderr}")
    return json.loads(lines[-1])


def measure(size, rounds, seconds, variant):
    """Alternating rounds at one size; the medians over the rounds."""
    h, w = (int(v) for v in size.split("x"))
    runs = {"ours": [], "torch": []}
    for r in range(rounds):
        o = ours(size, seconds, variant)
        t = ftfoot_torch.time_model(variant, h, w, seconds, THREADS)
        runs["ours"].append(o)
        runs["torch"].append(t)
        print(f"{size} round {r + 1}: ours {json.dumps(o)}\n    torch {json.dumps(t)}", file=sys.stderr)
        if o["threads"] != THREADS or t["threads"] != THREADS:
            sys.exit(f"thread counts differ from {THREADS}: ours {o['threads']}, torch {t['threads']}")
    med = {side: {key: statistics.median(x[key] for x in runs[side])
                  for key in ("train_step_ms", "infer_ms")} for side in runs}
    return h, w, med


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--size", default="360x640", help="HxW, or several: 180x320,360x640")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--variant", default="gfl4", choices=sorted(ftfoot_torch.VARIANTS))
    isa_cap.add_argument(ap)
    a = ap.parse_args()

    rows = [measure(size, a.rounds, a.seconds, a.variant) for size in a.size.split(",")]
    name = ftfoot_torch.VARIANTS[a.variant]
    print(f"{name}, float32, batch 1, {THREADS} threads, median of {a.rounds} alternating rounds "
          f"of {a.seconds:g} s each; ratio = ours / PyTorch; cap {a.cap or 'none'} "
          f"(torch dispatches to {isa_cap.torch_capability(ftfoot_torch.torch)})")
    print()
    print("| size | ours train step ms | PyTorch train step ms | ratio "
          "| ours inference ms | PyTorch inference ms | ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for h, w, m in rows:
        o_step, t_step = m["ours"]["train_step_ms"], m["torch"]["train_step_ms"]
        o_inf, t_inf = m["ours"]["infer_ms"], m["torch"]["infer_ms"]
        print(f"| {h}x{w} | {o_step:.1f} | {t_step:.1f} | {o_step / t_step:.2f} "
              f"| {o_inf:.1f} | {t_inf:.1f} | {o_inf / t_inf:.2f} |")


if __name__ == "__main__":
    main()
