"""Peak resident memory (max RSS) of one FtFoot training step and one inference, ours against
PyTorch, each in a fresh process measured by `/usr/bin/time -v` ("Maximum resident set size").

    python peak_memory.py [--sizes 180x320,360x640] [--modes train,infer] [--seconds 1]
                          [--bin target/release/deps/model_step-HASH] [--no-faer]

Build ours first: `cargo bench --bench model_step --no-run` (the binary is found under
target/release/deps unless --bin is given); run this script with the python that has torch.
One process at a time, in this order per size: ours with `--only none` (builds the model, the
optimizer and the inputs, runs nothing: our baseline), ours `--only MODE`, PyTorch `MODE` (this
script's `--torch-child`, see below), and once per size the plain `ftfoot_torch.py --time`
(training, then inference, in one process: a check that the child's figures are the script's).
Both sides run 2 threads, 2 warm-up calls and then at least 5 calls over `--seconds` (training;
half that for inference), as `model_step` and `ftfoot_torch.py --time` do.

PyTorch's child is `ftfoot_torch.time_model` itself with the timing loop of the phase not
measured skipped; it reads its own VmRSS right before the first call of the measured phase
(interpreter, torch, model, optimizer and inputs: PyTorch's baseline) and prints it.

Unless `--no-faer`, ours runs once more per case under `strace -f -e trace=mmap` to find faer's
per-thread GEMM packing buffers (mappings of 2 x L3 bytes, L3 from sysfs) and counts, from
/proc/PID/pagemap, how many of their pages are resident (polled every 0.1 s; pages once
touched stay, so the last reading before exit is the buffers' resident size at the peak or
above).
"""

import argparse
import glob
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
MIB = 1024 * 1024


def vm_status(pid="self"):
    """VmRSS, VmHWM, VmSize, VmPeak, RssAnon, RssFile of a process, in bytes (empty if it has
    gone)."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                key, _, rest = line.partition(":")
                if key in ("VmRSS", "VmHWM", "VmSize", "VmPeak", "RssAnon", "RssFile"):
                    out[key] = int(rest.split()[0]) * 1024
    except OSError:
        pass
    return out


# ---------------------------------------------------------------- PyTorch child


def torch_child(mode, size, seconds):
    sys.path.insert(0, HERE)
    import ftfoot_torch  # noqa: E402 (imports torch)

    real = ftfoot_torch.median_ms
    phases = iter(["train", "infer"])
    report = {}

    def median_ms(secs, f):
        phase = next(phases)
        if "baseline" not in report and (phase == mode or mode == "none"):
            report["baseline"] = vm_status()
        if phase != mode:
            return math.nan, math.nan, 0
        return real(secs, f)

    ftfoot_torch.median_ms = median_ms
    h, w = (int(v) for v in size.split("x"))
    result = ftfoot_torch.time_model("gfl4", h, w, seconds)
    base = report["baseline"]
    result.update(baseline_bytes=base["VmRSS"], baseline_anon_bytes=base["RssAnon"],
                  baseline_file_bytes=base["RssFile"])
    print(json.dumps(result))


# ---------------------------------------------------------------- measurement


def timed(cmd, env=None):
    """Runs `cmd` under /usr/bin/time -v; returns (max RSS bytes, stdout)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as t:
        p = subprocess.run(["/usr/bin/time", "-v", "-o", t.name] + cmd, env=env,
                           capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr}")
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", t.read())
        return int(m.group(1)) * 1024, p.stdout


def last_json(stdout):
    return json.loads([l for l in stdout.splitlines() if l.startswith("{")][-1])


def l3_bytes():
    for d in glob.glob("/sys/devices/system/cpu/cpu0/cache/index*"):
        with open(f"{d}/level") as f:
            if f.read().strip() != "3":
                continue
        with open(f"{d}/size") as f:
            s = f.read().strip()
        unit = {"K": 1024, "M": MIB}.get(s[-1], 1)
        return int(s.rstrip("KM")) * unit
    return None


MMAP = re.compile(r"^(\d+)\s+mmap\(NULL, (\d+),.*\) = (0x[0-9a-f]+)")
MMAP_START = re.compile(r"^(\d+)\s+mmap\(NULL, (\d+),.*<unfinished \.\.\.>")
MMAP_END = re.compile(r"^(\d+)\s+<\.\.\. mmap resumed>.*= (0x[0-9a-f]+)")


def resident_pages(pid, addr, length):
    with open(f"/proc/{pid}/pagemap", "rb") as f:
        f.seek(addr // 4096 * 8)
        data = f.read(length // 4096 * 8)
    return sum(1 for i in range(7, len(data), 8) if data[i] & 0x80)


def faer_buffers(cmd, env):
    """Runs `cmd` under strace; returns (buffer count, their size, resident bytes, VmSize)."""
    l3 = l3_bytes()
    want = (2 * l3, 2 * l3 + 256 * 1024)
    with tempfile.NamedTemporaryFile("r", suffix=".strace") as log:
        p = subprocess.Popen(["strace", "-f", "-qq", "-e", "trace=mmap", "-o", log.name] + cmd,
                             env=env, stdout=subprocess.DEVNULL)
        pid, pending, buffers, resident, vmsize, carry = None, {}, {}, 0, 0, ""
        while p.poll() is None:
            time.sleep(0.1)
            lines = (carry + log.read()).split("\n")
            carry = lines.pop()  # an unfinished last line, completed by the next read
            for line in lines:
                pid = pid or int(line.split()[0])
                m = MMAP.match(line)
                if m:
                    tid, size, addr = int(m[1]), int(m[2]), int(m[3], 16)
                elif (m := MMAP_START.match(line)):
                    pending[int(m[1])] = int(m[2])
                    continue
                elif (m := MMAP_END.match(line)) and int(m[1]) in pending:
                    size, addr = pending.pop(int(m[1])), int(m[2], 16)
                else:
                    continue
                if want[0] <= size <= want[1]:
                    buffers[addr] = size
            if pid and buffers:
                try:
                    now = sum(resident_pages(pid, a, s) for a, s in buffers.items()) * 4096
                    vmsize = max(vmsize, vm_status(pid).get("VmSize", 0))
                    resident = now
                except OSError:
                    pass
    return len(buffers), sum(buffers.values()), resident, vmsize


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", default="180x320,360x640")
    ap.add_argument("--modes", default="train,infer")
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--bin", help="our model_step binary (default: the newest under target)")
    ap.add_argument("--no-faer", action="store_true", help="skip the strace runs")
    ap.add_argument("--torch-child", metavar="MODE", help=argparse.SUPPRESS)
    ap.add_argument("--size", default="360x640", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.torch_child:
        return torch_child(a.torch_child, a.size, a.seconds)

    binary = a.bin or max((p for p in glob.glob(f"{ROOT}/target/release/deps/model_step-*")
                           if os.access(p, os.X_OK) and not p.endswith(".d")),
                          key=os.path.getmtime)
    env = dict(os.environ, RAYON_NUM_THREADS="2")
    secs = str(a.seconds)
    rows = []
    for size in a.sizes.split(","):
        ours_cmd = [binary, "--size", size, "--seconds", secs, "--only"]
        ours_base, _ = timed(ours_cmd + ["none"], env)
        for mode in a.modes.split(","):
            ours, out = timed(ours_cmd + [mode], env)
            ours_calls = last_json(out)["steps" if mode == "train" else "infers"]
            torch, out = timed([sys.executable, __file__, "--torch-child", mode, "--size", size,
                                "--seconds", secs], env)
            t = last_json(out)
            row = {"size": size, "mode": mode, "ours_mib": ours / MIB,
                   "ours_base_mib": ours_base / MIB, "ours_calls": ours_calls,
                   "torch_mib": torch / MIB, "torch_base_mib": t["baseline_bytes"] / MIB,
                   "torch_base_file_mib": t["baseline_file_bytes"] / MIB,
                   "torch_calls": t["steps" if mode == "train" else "infers"]}
            row["ratio"] = row["ours_mib"] / row["torch_mib"]
            row["ratio_beyond_base"] = ((row["ours_mib"] - row["ours_base_mib"])
                                        / (row["torch_mib"] - row["torch_base_mib"]))
            if not a.no_faer:
                n, size_b, res, vmsize = faer_buffers(ours_cmd + [mode], env)
                row.update(faer_buffers=n, faer_reserved_mib=size_b / MIB,
                           faer_resident_mib=res / MIB, ours_vmsize_mib=vmsize / MIB)
            rows.append(row)
            print(json.dumps({k: round(v, 2) if isinstance(v, float) else v
                              for k, v in row.items()}), flush=True)
        script, out = timed([sys.executable, os.path.join(HERE, "ftfoot_torch.py"), "--time",
                             "--size", size, "--seconds", secs], env)
        t = last_json(out)
        print(json.dumps({"size": size, "mode": "ftfoot_torch.py --time (train, then infer)",
                          "torch_mib": round(script / MIB, 2), "steps": t["steps"],
                          "infers": t["infers"]}), flush=True)

    print("\n| size | mode | ours MiB (beyond baseline) | PyTorch MiB (beyond baseline) "
          "| ratio (beyond baseline) | target |")
    print("|---|---|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['size']} | {r['mode']} "
              f"| {r['ours_mib']:.0f} ({r['ours_mib'] - r['ours_base_mib']:.0f}) "
              f"| {r['torch_mib']:.0f} ({r['torch_mib'] - r['torch_base_mib']:.0f}) "
              f"| **{r['ratio']:.2f}** ({r['ratio_beyond_base']:.2f}) | <= 0.6 |")


if __name__ == "__main__":
    main()
