"""The `--cap avx2` option of the compare scripts: both frameworks capped to AVX2 on a CPU that
has AVX-512, to see where each stands on a CPU without it.

Ours reads FOOTPRINTS_MAX_ISA (README.md, "Build"); it is set in the environment of our bench
child process only. PyTorch's kernels are capped by three variables, one per library: ATen's
own kernels (ATEN_CPU_CAPABILITY), oneDNN's convolutions (ONEDNN_MAX_CPU_ISA) and MKL's GEMMs
(MKL_ENABLE_INSTRUCTIONS). Torch runs in the compare script's own process and its libraries may
read these when they load, so `apply_before_torch` must run before `import torch`.
"""

import argparse
import os

OURS = {"avx2": {"FOOTPRINTS_MAX_ISA": "avx2"}}
TORCH = {"avx2": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2",
                  "MKL_ENABLE_INSTRUCTIONS": "AVX2"}}


def add_argument(ap):
    ap.add_argument("--cap", choices=sorted(OURS), default=None,
                    help="cap both frameworks' kernels at this instruction set "
                         "(default: what the CPU has)")


def apply_before_torch(argv):
    """Reads --cap from argv (before the script's own parser runs, which validates it again) and
    sets PyTorch's variables in this process's environment; returns the cap or None."""
    ap = argparse.ArgumentParser(add_help=False)
    add_argument(ap)
    cap = ap.parse_known_args(argv)[0].cap
    if cap:
        os.environ.update(TORCH[cap])
    return cap


def ours_env(cap, base=None):
    """The environment of our bench process for `cap` (None: `base` unchanged)."""
    env = dict(os.environ if base is None else base)
    if cap:
        env.update(OURS[cap])
    return env


def torch_capability(torch):
    """What ATen dispatches to, as torch reports it (to check that the cap took)."""
    get = getattr(getattr(torch.backends, "cpu", None), "get_cpu_capability", None)
    return get() if get else "unknown"
