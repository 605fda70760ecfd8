"""The FtFoot network (GFL4, and the GUIDE4 / STANDARD4 ablations) in PyTorch, written for the
speed comparison from the description in docs/method.md sections 2-3 (the section numbers
below are that file's), with the reference's state-dict names and shapes as listed in
layers/tests/fixtures/state-dicts/ (checked on every run).

The building blocks (Basic2d, Basic2dTrans, BasicBlock, the unfold-multiply-sum local conv
inside GFL, Standard, RandomWalk) are those of layers/tests/fixtures/make_fixtures.py, imported
from there. Batch norm is torch.nn.BatchNorm2d: it differs from the reference's SyncBatchNorm
only in how the running statistics are updated, which costs the same.

    python ftfoot_torch.py --time [--size 360x640] [--variant gfl4] [--seconds 10]
        one JSON line of medians (ms), the keys of `cargo bench --bench model_step`
    python ftfoot_torch.py --export DIR [--variant gfl4]
        DIR/<variant>.state.safetensors (float64 state dict, random weights and running
        statistics) and DIR/<variant>.io.safetensors (inputs; in eval mode the outputs, the
        four losses under a fixed flip and a fixed crop and the gradients of the crop total; in
        train mode without dropout the crop step's losses, gradients and the running statistics
        after it, torch.nn.BatchNorm2d style); checked by
        `cargo run --release --example torch_model_check -- DIR`.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "layers", "tests", "fixtures"))
from make_fixtures import GFL, Basic2d, Basic2dTrans, BasicBlock, RandomWalk, Standard  # noqa: E402

STATE_DICTS = os.path.join(ROOT, "layers", "tests", "fixtures", "state-dicts")
VARIANTS = {"gfl4": "GFL4", "guide4": "GUIDE4", "standard4": "STANDARD4"}
NEGATIVE_RATIO = 0.1  # weight of the unlabeled pixels in the footprint cross-entropy


def make_fusion(variant, c):
    if variant == "gfl4":
        return GFL(c)
    if variant == "guide4":
        return GFL(c, confidence=False)
    return Standard(c)


def layer(cin, cout):
    """`_make_layer`: two BasicBlocks, the first with stride 2 and the projection."""
    return nn.Sequential(BasicBlock(cin, cout, stride=2), BasicBlock(cout, cout))


def crop_like(x, like):
    """Keeps the first rows and columns, to the size of `like`."""
    return x[:, :, : like.shape[2], : like.shape[3]]


class FtFoot(nn.Module):
    """Sections 2.3-2.8; the attribute order is the reference's registration order."""

    def __init__(self, variant="gfl4", bc=4):
        super().__init__()
        c = [2 * bc, 4 * bc, 8 * bc, 16 * bc, 16 * bc, 16 * bc]
        # extraction network and surface-normal head
        self.layer1_0 = Basic2d(4, c[0], k=5, pad=2)
        self.layer1_1 = layer(c[0], c[1])
        self.layer1_2 = layer(c[1], c[2])
        self.layer1_3 = layer(c[2], c[3])
        self.layer1_4 = layer(c[3], c[4])
        self.layer1_5 = layer(c[4], c[5])
        self.dlayer1_4 = Basic2dTrans(c[5], c[4])
        self.dlayer1_3 = Basic2dTrans(2 * c[4], c[3])
        self.dlayer1_2 = Basic2dTrans(2 * c[3], c[2])
        self.dlayer1_1 = Basic2dTrans(2 * c[2], c[1])
        self.dlayer1_0 = Basic2dTrans(2 * c[1], c[1])
        self.layer2_0 = nn.Conv2d(c[1], 3, 3, 1, 1)
        # fusion network: the guides are registered before the encoder
        f = [4 * bc, 8 * bc, 16 * bc, 16 * bc, 16 * bc]
        self.guide1 = make_fusion(variant, f[0])
        self.guide2 = make_fusion(variant, f[1])
        self.guide3 = make_fusion(variant, f[2])
        self.guide4 = make_fusion(variant, f[3])
        self.layer3_1 = layer(3, f[0])
        self.layer3_2 = layer(f[0], f[1])
        self.layer3_3 = layer(f[1], f[2])
        self.layer3_4 = layer(f[2], f[3])
        self.layer3_5 = layer(f[3], f[4])
        self.dlayer4_4 = Basic2dTrans(2 * f[4], f[3])
        self.dlayer4_3 = Basic2dTrans(2 * f[3], f[2])
        # footprint supervision module and head
        self.random_walk = RandomWalk(16 * bc)
        self.layer5_1 = BasicBlock(16 * bc, 16 * bc, act=False)
        self.layer5_2 = nn.Sequential(nn.Dropout2d(0.1), nn.Conv2d(16 * bc, 2, 1))

    def forward(self, rgbd):
        x1_0 = self.layer1_0(rgbd)
        x1_1 = self.layer1_1(x1_0)
        x1_2 = self.layer1_2(x1_1)
        x1_3 = self.layer1_3(x1_2)
        x1_4 = self.layer1_4(x1_3)
        x1_5 = self.layer1_5(x1_4)
        dx1_4 = crop_like(self.dlayer1_4(x1_5), x1_4)
        dx1_3 = crop_like(self.dlayer1_3(torch.cat([dx1_4, x1_4], 1)), x1_3)
        dx1_2 = crop_like(self.dlayer1_2(torch.cat([dx1_3, x1_3], 1)), x1_2)
        dx1_1 = crop_like(self.dlayer1_1(torch.cat([dx1_2, x1_2], 1)), x1_1)
        dx1_0 = self.dlayer1_0(torch.cat([dx1_1, x1_1], 1))
        sn = normalise_normals(self.layer2_0(dx1_0))

        g1 = self.guide1(dx1_1, self.layer3_1(sn))
        g2 = self.guide2(dx1_2, self.layer3_2(g1))
        g3 = self.guide3(dx1_3, self.layer3_3(g2))
        g4 = self.guide4(dx1_4, self.layer3_4(g3))
        x3_5 = self.layer3_5(g4)
        dx4_4 = crop_like(self.dlayer4_4(torch.cat([x1_5, x3_5], 1)), g4)
        dc4_3 = self.dlayer4_3(torch.cat([dx4_4, g4], 1))

        feat = self.random_walk(dc4_3)
        trav = self.layer5_2(self.layer5_1(feat))
        return {"feat": feat, "sn": sn, "trav": trav}


def normalise_normals(raw):
    """Section 2.4: unit vectors, except where the squared length is below 1e-2."""
    s = (raw * raw).sum(1, keepdim=True)
    s = torch.where(s < 1e-2, torch.ones_like(s), s)
    return torch.nan_to_num(raw / s.sqrt(), nan=0.0, posinf=0.0, neginf=0.0)


def init_like_reference(model):
    """Section 2.9: Conv2d weights truncated normal (+-2 sigma), sigma = sqrt(1.3 * 2 / fan_in),
    biases 0; ConvTranspose2d keeps PyTorch's default; BN 1 / 0; the random walk's gamma 0."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.Conv2d):
                sigma = math.sqrt(1.3 * 2 / (m.kernel_size[0] * m.kernel_size[1] * m.in_channels))
                nn.init.trunc_normal_(m.weight, std=sigma, a=-2 * sigma, b=2 * sigma)
                if m.bias is not None:
                    m.bias.zero_()
            elif isinstance(m, nn.BatchNorm2d):
                m.weight.fill_(1.0)
                m.bias.zero_()
        model.random_walk.gamma.zero_()


def check_state_dict(model, variant):
    """The names, order and shapes of layers/tests/fixtures/state-dicts/<VARIANT>-state-dict.txt."""
    name = VARIANTS[variant]
    with open(os.path.join(STATE_DICTS, f"{name}-state-dict.txt")) as f:
        header, *lines = f.read().splitlines()
    want = [(n, tuple(int(d) for d in s.strip("()").split(",") if d.strip())) for n, s in
            (ln.split("\t") for ln in lines)]
    got = [(n, tuple(t.shape)) for n, t in model.state_dict().items()]
    assert got == want, f"{name}: state dict differs from the reference list, e.g. " + str(
        [(g, w) for g, w in zip(got, want) if g != w][:3] or (len(got), len(want)))
    params = sum(p.numel() for p in model.parameters())
    assert f" {params} parameters" in header, f"{name}: {params} parameters, reference: {header}"
    return params


# ---------------------------------------------------------------- one training step
def crop_size(h, w):
    """The reference's 20 x 40 crop at 360 x 640, scaled with the input (train/selfsup.rs)."""
    return max(1, round(h * 20 / 360)), max(1, round(w * 40 / 640))


def transform_input(x, t):
    """t = ("flip",) or ("crop", corner, rows, cols); corner 0 top-left .. 3 bottom-right."""
    if t[0] == "flip":
        return torch.flip(x, [3])
    _, corner, rows, cols = t
    h, w = x.shape[2], x.shape[3]
    r0 = rows if corner >= 2 else 0
    c0 = cols if corner % 2 == 1 else 0
    return x[:, :, r0 : r0 + h - rows, c0 : c0 + w - cols]


def align(feat, feat_ss, t):
    """(prediction, target) of L_ss: feat cut to the kept corner, or feat_ss flipped back."""
    if t[0] == "flip":
        return feat, torch.flip(feat_ss, [3])
    corner = t[1]
    h, w, hs, ws = feat.shape[2], feat.shape[3], feat_ss.shape[2], feat_ss.shape[3]
    r0 = h - hs if corner >= 2 else 0
    c0 = w - ws if corner % 2 == 1 else 0
    return feat[:, :, r0 : r0 + hs, c0 : c0 + ws], feat_ss


def draw_transform(gen, h, w):
    """Flip or crop with equal odds, the corner by quartile (section 3)."""
    if torch.randint(1, 3, (1,), generator=gen).item() == 1:
        return ("flip",)
    corner = min(3, int(torch.rand(1, generator=gen).item() * 4))
    return ("crop", corner, *crop_size(h, w))


def losses(model, rgbd, normals, footprint, t):
    """Both forwards of a step (the second without gradients, in the model's current mode) and
    L_ss, L_se, L_ce, L_sn as section 3 describes them."""
    out = model(rgbd)
    with torch.no_grad():
        feat_ss = model(transform_input(rgbd, t))["feat"]
    pred, target = align(out["feat"], feat_ss, t)
    l_ss = F.mse_loss(pred, target.detach())

    h, w = rgbd.shape[2], rgbd.shape[3]
    pred_up = F.interpolate(out["trav"], size=(h, w), mode="bilinear", align_corners=True)
    log_p = F.log_softmax(pred_up, 1)
    l_se = -(log_p.exp() * log_p).sum(1).mean()

    pos = footprint > 0
    ce = F.cross_entropy(pred_up, pos.long(), reduction="none")
    ce_pos = ce[pos].mean() if pos.any() else ce.sum() * 0
    ce_neg = ce[~pos].mean() if (~pos).any() else ce.sum() * 0
    l_ce = ce_pos + NEGATIVE_RATIO * ce_neg

    sn = crop_like(out["sn"], rgbd)
    valid = (normals > -1).to(sn.dtype)
    sq = (((sn - normals) * valid) ** 2).sum((1, 2, 3))
    l_sn = (sq / valid.sum((1, 2, 3)).clamp(min=1)).sqrt().mean()
    return {"ss": l_ss, "se": l_se, "ce": l_ce, "sn": l_sn}


def adamw(model, lr=1e-3, weight_decay=1e-2):
    """The reference's two groups: no weight decay for 1-D parameters (layers optim
    `no_decay_for_1d`); lr and decay as benches/model_step.rs."""
    decay = [p for p in model.parameters() if p.ndim > 1]
    no_decay = [p for p in model.parameters() if p.ndim <= 1]
    return torch.optim.AdamW([{"params": decay, "weight_decay": weight_decay},
                              {"params": no_decay, "weight_decay": 0.0}], lr=lr)


def bench_inputs(h, w, gen):
    """As benches/model_step.rs: uniform RGB-D in [0, 1], uniform normals in [-1, 1], and a
    footprint band in the lower middle of the image."""
    rgbd = torch.rand(1, 4, h, w, generator=gen)
    normals = torch.rand(1, 3, h, w, generator=gen) * 2 - 1
    y = torch.arange(h).view(h, 1)
    x = torch.arange(w).view(1, w)
    band = (y > h // 2) & (x > w * 2 // 5) & (x < w * 3 // 5)
    return rgbd, normals, band.to(rgbd.dtype).view(1, h, w)


def median_ms(seconds, f):
    """2 warm-up calls, then at least 5 timed calls, up to `seconds` (as model_step.rs)."""
    for _ in range(2):
        f()
    times = []
    start = time.perf_counter()
    while len(times) < 5 or time.perf_counter() - start < seconds:
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), min(times), len(times)


def time_model(variant, h, w, seconds, threads=2):
    """Medians (ms) of one training step and one inference, float32, batch 1."""
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    model = FtFoot(variant)
    params = check_state_dict(model, variant)
    init_like_reference(model)
    gen = torch.Generator().manual_seed(2)
    rgbd, normals, footprint = bench_inputs(h, w, gen)
    opt = adamw(model)

    def step():
        t = draw_transform(gen, h, w)
        terms = losses(model, rgbd, normals, footprint, t)
        total = terms["ss"] + terms["se"] + terms["ce"] + terms["sn"]  # ORFD weights, all 1
        total.backward()
        opt.step()
        opt.zero_grad()

    def infer():
        with torch.no_grad():
            model(rgbd)

    model.train()
    step_ms, step_min, steps = median_ms(seconds, step)
    model.eval()
    infer_ms, infer_min, infers = median_ms(seconds / 2, infer)
    return {"variant": VARIANTS[variant], "height": h, "width": w, "params": params,
            "threads": torch.get_num_threads(), "train_step_ms": round(step_ms, 2),
            "train_step_min_ms": round(step_min, 2), "steps": steps,
            "infer_ms": round(infer_ms, 2), "infer_min_ms": round(infer_min, 2), "infers": infers}


# ---------------------------------------------------------------- equivalence export
EXPORT_SIZE = (96, 128)
EXPORT_CROP = ("crop", 3, 20, 40)


def randomise(model, rgbd, gen):
    """Random weights, and running statistics that keep the eval-mode activations O(1) but are
    not the exact batch statistics (so that a wrong BN formula or a swapped buffer shows)."""
    with torch.no_grad():
        for p in model.parameters():
            scale = 1.2 / math.sqrt(p[0].numel()) if p.ndim > 1 else 0.1
            p.copy_(torch.randn(p.shape, generator=gen) * scale)
        bns = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
        for m in bns:
            m.weight.copy_(torch.rand(m.weight.shape, generator=gen) + 0.5)
            m.num_batches_tracked.fill_(3)
        model.random_walk.gamma.fill_(0.7)
        calibrate_running_stats(model, bns, rgbd, gen)


def calibrate_running_stats(model, bns, x, gen):
    """One eval-mode forward on the check's input in which each BN first sets its running
    statistics from its own input (perturbed), so that every layer is calibrated on what the
    eval-mode layers before it give; statistics from train-mode forwards do not carry over, as
    the GFL's products amplify any mismatch."""

    def take_stats(m, args):
        v = args[0]
        c = v.shape[1]
        m.running_mean.copy_(v.mean((0, 2, 3)) + torch.randn(c, generator=gen) * 0.05)
        # + 0.1: a channel that happens to be (nearly) dead here must not get a divisor ~ eps
        var = v.var((0, 2, 3), unbiased=False) + 0.1
        m.running_var.copy_(var * (torch.rand(c, generator=gen) * 0.4 + 0.8))

    hooks = [m.register_forward_pre_hook(take_stats) for m in bns]
    model.eval()
    model(x)
    for h in hooks:
        h.remove()


def export(variant, out_dir):
    torch.set_default_dtype(torch.float64)
    gen = torch.Generator().manual_seed(20260513)
    model = FtFoot(variant)
    check_state_dict(model, variant)
    h, w = EXPORT_SIZE
    rgbd, normals, footprint = bench_inputs(h, w, gen)
    normals[:, :, : h // 4] = -1.0  # rows without ground truth
    normals[:, 1, h // 2 :, : w // 8] = -1.0  # and single invalid components
    randomise(model, rgbd, gen)
    state = {k: v.clone().contiguous() for k, v in model.state_dict().items()}

    # eval mode: the outputs, the losses under both transforms, the crop step's gradients
    model.eval()
    io = {"input.rgbd": rgbd, "input.normals": normals, "input.footprint": footprint}
    with torch.no_grad():
        out = model(rgbd)
        for k in ("feat", "sn", "trav"):
            io[f"output.{k}"] = out[k]
        for tag, t in (("flip", ("flip",)), ("crop", EXPORT_CROP)):
            for k, v in losses(model, rgbd, normals, footprint, t).items():
                io[f"loss.{tag}.{k}"] = v.reshape(1)
    terms = losses(model, rgbd, normals, footprint, EXPORT_CROP)
    sum(terms.values()).backward()
    for k, p in model.named_parameters():
        io[f"grad.{k}"] = p.grad.clone()

    # train mode, the step as timed (batch statistics, running statistics updated by both
    # forwards), with dropout off so that no random mask has to be shared
    model.zero_grad()
    model.layer5_2[0].p = 0.0
    model.train()
    terms = losses(model, rgbd, normals, footprint, EXPORT_CROP)
    sum(terms.values()).backward()
    for k, v in terms.items():
        io[f"train.loss.{k}"] = v.detach().reshape(1)
    for k, p in model.named_parameters():
        io[f"train.grad.{k}"] = p.grad.clone()
    for k, b in model.named_buffers():
        io[f"train.after.{k}"] = b.to(torch.float64).reshape(b.shape)

    from safetensors.torch import save_file

    os.makedirs(out_dir, exist_ok=True)
    name = VARIANTS[variant]
    save_file(state, os.path.join(out_dir, f"{name}.state.safetensors"))
    save_file({k: v.contiguous() for k, v in io.items()},
              os.path.join(out_dir, f"{name}.io.safetensors"),
              metadata={"crop": ",".join(str(v) for v in EXPORT_CROP[1:])})
    scale = {k: f"{out[k].abs().max().item():.3g}" for k in ("feat", "sn", "trav")}
    print(f"{name}: wrote {out_dir}/{name}.{{state,io}}.safetensors; max |output| {scale}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--variant", default="gfl4", choices=sorted(VARIANTS))
    ap.add_argument("--size", default="360x640")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--threads", type=int, default=2)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--time", action="store_true")
    mode.add_argument("--export", metavar="DIR")
    a = ap.parse_args()
    if a.export:
        export(a.variant, a.export)
    else:
        h, w = (int(v) for v in a.size.split("x"))
        print(json.dumps(time_model(a.variant, h, w, a.seconds, a.threads)))


if __name__ == "__main__":
    main()
