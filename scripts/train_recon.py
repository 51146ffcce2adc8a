#!/usr/bin/python3
"""Train evortho's learned event reconstruction (issue 19) on simulated flights.

    scripts/make_recon_data.sh DATA train
    nice -n 5 /usr/bin/python3 scripts/train_recon.py DATA/train -o models/recon_unet.onnx

Data (scripts/make_recon_data.sh): flights of `evortho simulate` whose truth/cam0
holds the exact intensity at the event camera every 5 ms. A training clip is L
recurrent steps of `step_ms` (25 ms) at one random crop of the sensor; each step
gets the voxel grid of its window, computed exactly as events/reconstruction.cc
VoxelGrid does it over the *whole* sensor (B bins, polarity +-1 bilinear in time,
non-zero cells normalised to mean 0 / sd 1) and then cropped, and the target is
the true intensity (sRGB gray / 255) at the end of the window. The state starts
from zero at the clip start, as in `evortho prepare` (state zero `--history`
before each frame). Augmentation: extra background-noise events (0-2 Hz per
pixel, random polarity, before normalisation), random flips and transposes.

Network: a small recurrent U-Net (ConvGRU at full resolution with 4 channels and
at 1/4 resolution with 24 channels, FireNet/E2VID ideas: Scheerlinck et al. WACV
2020, Rebecq et al. TPAMI 2019), ~45k parameters, exported to ONNX with only
Conv, ConvTranspose, Relu, Sigmoid, Tanh, Mul, Add, Sub, Concat (OpenCV cv::dnn).
Inputs `events` 1xBxHxW, `state` 1x4xHxW, `state2` 1x24x(H/4)x(W/4); outputs
`image`, `state_out`, `state2_out`; H and W multiples of 4 (the C++ side pads).

Loss, per step and per crop: the output is mapped to the target by the least
squares affine fit a*out + b (the same fit the evaluation makes: absolute
brightness is not observable from events), then MSE + 0.5 * (1 - SSIM)
(Gaussian 11x11, sigma 1.5), averaged over steps, skipping the first
`warmup_steps` steps (their state has seen few events).

Fixed seeds (numpy, torch); torch.set_num_threads(--threads) (1 by default; run
with OMP_NUM_THREADS=1). The shipped model's exact command is in models/README.md. Writes the ONNX
model, a JSON log (losses per iteration, data, timing, load average) and a loss
figure next to it.
"""
import argparse
import csv
import json
import math
import os
import sys
import time

import h5py
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image

BINS = 5
S0 = 4    # full-resolution state channels
S2 = 24   # 1/4-resolution state channels


# --- data ---------------------------------------------------------------------
def voxel_grid(x, y, t, p, t0, t1, bins, width, height):
    """events/reconstruction.cc VoxelGrid: (bins, height, width) float32."""
    v = np.zeros(bins * height * width, np.float64)
    span = float(max(1, t1 - t0))
    tn = (bins - 1) * (t - t0).astype(np.float64) / span
    b0 = np.clip(np.floor(tn).astype(np.int64), 0, bins - 1)
    w1 = np.clip(tn - b0, 0.0, 1.0)
    pol = np.where(p > 0, 1.0, -1.0)
    idx = y.astype(np.int64) * width + x.astype(np.int64)
    plane = width * height
    v += np.bincount(b0 * plane + idx, pol * (1.0 - w1), minlength=v.size)
    nxt = b0 + 1 < bins
    v += np.bincount((b0[nxt] + 1) * plane + idx[nxt], (pol * w1)[nxt], minlength=v.size)
    v = v.astype(np.float32)
    nz = v != 0
    if nz.sum() > 1:
        vals = v[nz].astype(np.float64)
        mean = vals.mean()
        sd = math.sqrt(max(1e-12, (vals * vals).mean() - mean * mean))
        v[nz] = ((vals - mean) / sd).astype(np.float32)
    return v.reshape(bins, height, width)


def load_sequence(seq):
    with h5py.File(os.path.join(seq, "events.h5"), "r") as f:
        g = f["/prophesee/left"]
        w, h = int(g.attrs["width"]), int(g.attrs["height"])
        ev = {k: g[k][:] for k in ("x", "y", "t", "p")}
    frames = []
    with open(os.path.join(seq, "truth/cam0/frames.csv")) as f:
        for row in csv.DictReader(f):
            frames.append((row["file"], int(round(float(row["t"]) * 1e6))))
    return ev, frames, w, h


def make_clips(seq, rng, args):
    """Clips (voxels L x B x c x c float16, targets L x c x c uint8) of one flight."""
    ev, frames, w, h = load_sequence(seq)
    t_all = ev["t"]
    step_us = int(args.step_ms * 1000)
    frame_dt = frames[1][1] - frames[0][1]
    stride = max(1, int(round(step_us / frame_dt)))
    c = args.crop
    clips_v, clips_y = [], []
    t_first, t_last = int(t_all[0]), int(t_all[-1])
    valid = [k for k in range(len(frames)) if frames[k][1] - step_us * args.steps >= t_first
             and frames[k][1] <= t_last]
    if not valid:
        return clips_v, clips_y
    cache = {}
    for _ in range(args.clips_per_seq):
        k_end = int(rng.choice(valid))
        ks = [k_end - stride * (args.steps - 1 - j) for j in range(args.steps)]
        if ks[0] < 0:
            continue
        x0 = int(rng.integers(0, w - c + 1))
        y0 = int(rng.integers(0, h - c + 1))
        noise_hz = float(rng.uniform(0, 2.0)) if rng.random() < 0.5 else 0.0
        vs, ys = [], []
        for k in ks:
            t1 = frames[k][1]
            t0 = t1 - step_us
            i0, i1 = np.searchsorted(t_all, [t0, t1], side="left")
            x, y, t, p = ev["x"][i0:i1], ev["y"][i0:i1], t_all[i0:i1], ev["p"][i0:i1]
            if noise_hz > 0:
                n = rng.poisson(noise_hz * w * h * step_us * 1e-6)
                x = np.concatenate([x, rng.integers(0, w, n).astype(x.dtype)])
                y = np.concatenate([y, rng.integers(0, h, n).astype(y.dtype)])
                tt = np.concatenate([t, rng.integers(t0, t1, n).astype(t.dtype)])
                p = np.concatenate([p, rng.integers(0, 2, n).astype(p.dtype)])
                order = np.argsort(tt, kind="stable")
                x, y, t, p = x[order], y[order], tt[order], p[order]
            if noise_hz > 0:
                v = voxel_grid(x, y, t, p, t0, t1, BINS, w, h)
            else:
                if ("v", k) not in cache:
                    cache[("v", k)] = voxel_grid(x, y, t, p, t0, t1, BINS, w, h)
                v = cache[("v", k)]
            vs.append(v[:, y0:y0 + c, x0:x0 + c].astype(np.float16))
            if k not in cache:
                cache[k] = np.asarray(Image.open(os.path.join(seq, "truth/cam0", frames[k][0]))
                                      .convert("L"))
            ys.append(cache[k][y0:y0 + c, x0:x0 + c])
        clips_v.append(np.stack(vs))
        clips_y.append(np.stack(ys))
    return clips_v, clips_y


# --- model --------------------------------------------------------------------
class ConvGRU(nn.Module):
    def __init__(self, cin, hid, k=3):
        super().__init__()
        self.z = nn.Conv2d(cin + hid, hid, k, padding=k // 2)
        self.r = nn.Conv2d(cin + hid, hid, k, padding=k // 2)
        self.n = nn.Conv2d(cin + hid, hid, k, padding=k // 2)

    def forward(self, x, h):
        xh = torch.cat([x, h], 1)
        z = torch.sigmoid(self.z(xh))
        r = torch.sigmoid(self.r(xh))
        n = torch.tanh(self.n(torch.cat([x, r * h], 1)))
        return h + z * (n - h)  # = (1 - z) h + z n, without a constant


class RecurrentUNet(nn.Module):
    def __init__(self):
        super().__init__()
        self.gru0 = ConvGRU(BINS, S0)
        self.e1 = nn.Conv2d(BINS + S0, 16, 3, stride=2, padding=1)
        self.e2 = nn.Conv2d(16, S2, 3, stride=2, padding=1)
        self.gru2 = ConvGRU(S2, S2)
        self.u1 = nn.ConvTranspose2d(S2, 16, 2, stride=2)
        self.d1 = nn.Conv2d(32, 16, 3, padding=1)
        self.u0 = nn.ConvTranspose2d(16, 8, 2, stride=2)
        self.d0 = nn.Conv2d(8 + S0 + BINS, 8, 3, padding=1)
        self.pred = nn.Conv2d(8, 1, 1)

    def forward(self, events, state, state2):
        h0 = self.gru0(events, state)
        e1 = F.relu(self.e1(torch.cat([events, h0], 1)))
        e2 = F.relu(self.e2(e1))
        h2 = self.gru2(e2, state2)
        d1 = F.relu(self.d1(torch.cat([F.relu(self.u1(h2)), e1], 1)))
        d0 = F.relu(self.d0(torch.cat([F.relu(self.u0(d1)), h0, events], 1)))
        return self.pred(d0), h0, h2


# --- loss ---------------------------------------------------------------------
def gaussian_window(size=11, sigma=1.5):
    g = torch.exp(-((torch.arange(size) - size // 2) ** 2).float() / (2 * sigma * sigma))
    g = g / g.sum()
    return (g[:, None] * g[None, :])[None, None]


def affine_fit(out, y):
    """Least-squares a*out + b -> y per image (N x 1 x H x W)."""
    mo = out.mean((2, 3), keepdim=True)
    my = y.mean((2, 3), keepdim=True)
    cov = ((out - mo) * (y - my)).mean((2, 3), keepdim=True)
    var = ((out - mo) ** 2).mean((2, 3), keepdim=True)
    a = cov / (var + 1e-6)
    return a * (out - mo) + my


def ssim(x, y, win):
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    mx, my = F.conv2d(x, win), F.conv2d(y, win)
    sxx = F.conv2d(x * x, win) - mx * mx
    syy = F.conv2d(y * y, win) - my * my
    sxy = F.conv2d(x * y, win) - mx * my
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return s.mean((1, 2, 3))


def clip_loss(model, vox, tgt, win, warmup):
    """vox N x L x B x c x c, tgt N x L x c x c in [0,1]."""
    n, steps, _, c, _ = vox.shape
    h0 = torch.zeros(n, S0, c, c)
    h2 = torch.zeros(n, S2, c // 4, c // 4)
    total, mse_sum, ssim_sum, count = 0.0, 0.0, 0.0, 0
    for k in range(steps):
        out, h0, h2 = model(vox[:, k], h0, h2)
        if k < warmup:
            continue
        y = tgt[:, k:k + 1]
        fit = affine_fit(out, y)
        mse = ((fit - y) ** 2).mean()
        s = ssim(fit, y, win).mean()
        total = total + mse + 0.5 * (1 - s)
        mse_sum += float(mse)
        ssim_sum += float(s)
        count += 1
    return total / count, mse_sum / count, ssim_sum / count


def augment(vox, tgt, rng):
    if rng.random() < 0.5:
        vox, tgt = vox.flip(-1), tgt.flip(-1)
    if rng.random() < 0.5:
        vox, tgt = vox.flip(-2), tgt.flip(-2)
    if rng.random() < 0.5:
        vox, tgt = vox.transpose(-1, -2), tgt.transpose(-1, -2)
    return vox, tgt


# --- export -------------------------------------------------------------------
def export_onnx(model, path):
    model.eval()
    h, w = 32, 48
    args = (torch.zeros(1, BINS, h, w), torch.zeros(1, S0, h, w), torch.zeros(1, S2, h // 4, w // 4))
    dyn = {"events": {2: "H", 3: "W"}, "state": {2: "H", 3: "W"}, "state2": {2: "H4", 3: "W4"},
           "image": {2: "H", 3: "W"}, "state_out": {2: "H", 3: "W"},
           "state2_out": {2: "H4", 3: "W4"}}
    torch.onnx.export(model, args, path, input_names=["events", "state", "state2"],
                      output_names=["image", "state_out", "state2_out"], opset_version=11,
                      dynamic_axes=dyn, do_constant_folding=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("train_dir", help="folder of simulated sequences (make_recon_data.sh train)")
    ap.add_argument("-o", "--output", required=True, help="ONNX model to write")
    ap.add_argument("--steps", type=int, default=12, help="recurrent steps per clip")
    ap.add_argument("--step-ms", type=float, default=25.0, help="events per step (ms)")
    ap.add_argument("--crop", type=int, default=64, help="crop size (px, multiple of 4)")
    ap.add_argument("--clips-per-seq", type=int, default=40)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--warmup-steps", type=int, default=2)
    ap.add_argument("--minutes", type=float, default=40.0, help="training wall-time budget")
    ap.add_argument("--max-iters", type=int, default=100000)
    ap.add_argument("--lr", type=float, default=2e-3)
    # One thread: on a shared, loaded machine two threads made 8x fewer
    # iterations (every parallel region waits for a descheduled thread).
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--val-fraction", type=float, default=0.1)
    args = ap.parse_args()
    assert args.crop % 4 == 0

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    log = {"args": vars(args), "load_average_start": os.getloadavg(), "iters": []}

    t_data = time.time()
    seqs = sorted(d for d in os.listdir(args.train_dir)
                  if os.path.exists(os.path.join(args.train_dir, d, "truth/meta.json")))
    vox, tgt, owner = [], [], []
    for s in seqs:
        v, y = make_clips(os.path.join(args.train_dir, s), rng, args)
        vox += v
        tgt += y
        owner += [s] * len(v)
        print(f"data: {s}: {len(v)} clips", flush=True)
    vox = torch.from_numpy(np.stack(vox))            # N L B c c float16
    tgt = torch.from_numpy(np.stack(tgt))            # N L c c uint8
    n = vox.shape[0]
    perm = rng.permutation(n)
    n_val = max(1, int(n * args.val_fraction))
    val_idx, train_idx = perm[:n_val], perm[n_val:]
    log["data"] = {"sequences": seqs, "clips": int(n), "train_clips": int(len(train_idx)),
                   "val_clips": int(n_val), "seconds": time.time() - t_data}
    print(f"data: {n} clips ({len(train_idx)} train, {n_val} val) in "
          f"{time.time() - t_data:.0f} s", flush=True)

    model = RecurrentUNet()
    n_params = sum(p.numel() for p in model.parameters())
    log["parameters"] = n_params
    print(f"model: {n_params} parameters", flush=True)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    win = gaussian_window()

    def batch(idx):
        v = vox[idx].float()
        y = tgt[idx].float() / 255.0
        return v, y

    def validate():
        model.eval()
        with torch.no_grad():
            ls, ms, ss = [], [], []
            for i in range(0, n_val, args.batch):
                v, y = batch(val_idx[i:i + args.batch])
                l, m, s = clip_loss(model, v, y, win, args.warmup_steps)
                ls.append(l.item()), ms.append(m), ss.append(s)
        model.train()
        return float(np.mean(ls)), float(np.mean(ms)), float(np.mean(ss))

    budget_s = args.minutes * 60
    t0 = time.time()
    it = 0
    best = None
    while it < args.max_iters and time.time() - t0 < budget_s:
        frac = min(1.0, (time.time() - t0) / budget_s)
        lr = args.lr * 0.5 * (1 + math.cos(math.pi * frac))
        for g in opt.param_groups:
            g["lr"] = lr
        idx = rng.choice(train_idx, args.batch, replace=False)
        v, y = batch(idx)
        v, y = augment(v, y, rng)
        loss, mse, s = clip_loss(model, v, y, win, args.warmup_steps)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        rec = {"iter": it, "t_s": time.time() - t0, "lr": lr, "loss": loss.item(), "mse": mse,
               "ssim": s}
        if it % 200 == 0:
            vl, vm, vs = validate()
            rec.update({"val_loss": vl, "val_mse": vm, "val_ssim": vs})
            print(f"it {it} t {rec['t_s']:.0f}s loss {loss.item():.4f} ssim {s:.3f} | "
                  f"val loss {vl:.4f} ssim {vs:.3f} load {os.getloadavg()[0]:.1f}", flush=True)
            if best is None or vl < best[0]:
                best = (vl, it, {k: p.detach().clone() for k, p in model.state_dict().items()})
            torch.save(model.state_dict(), args.output + ".pt")
        log["iters"].append(rec)
        it += 1
    vl, vm, vs = validate()
    log["final_val"] = {"loss": vl, "mse": vm, "ssim": vs, "iter": it}
    if best is not None and best[0] < vl:
        model.load_state_dict(best[2])
        log["kept"] = {"iter": best[1], "val_loss": best[0]}
    else:
        log["kept"] = {"iter": it, "val_loss": vl}
    log["train_seconds"] = time.time() - t0
    log["load_average_end"] = os.getloadavg()
    torch.save(model.state_dict(), args.output + ".pt")
    export_onnx(model, args.output)
    with open(args.output + ".log.json", "w") as f:
        json.dump(log, f)
    print(f"wrote {args.output} ({os.path.getsize(args.output)} bytes) after {it} iterations, "
          f"{log['train_seconds'] / 60:.1f} min; kept iter {log['kept']['iter']}", flush=True)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        its = [r["iter"] for r in log["iters"]]
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
        ax[0].plot(its, [r["loss"] for r in log["iters"]], lw=0.5, label="train")
        vi = [r for r in log["iters"] if "val_loss" in r]
        ax[0].plot([r["iter"] for r in vi], [r["val_loss"] for r in vi], "o-", label="val")
        ax[0].set_xlabel("iteration"), ax[0].set_ylabel("loss"), ax[0].legend()
        ax[1].plot([r["iter"] for r in vi], [r["val_ssim"] for r in vi], "o-")
        ax[1].set_xlabel("iteration"), ax[1].set_ylabel("val SSIM (crop, affine fit)")
        fig.tight_layout()
        fig.savefig(os.path.splitext(args.output)[0] + "_training.png", dpi=80)
    except Exception as e:  # the figure is optional
        print(f"no figure: {e}", file=sys.stderr)


if __name__ == "__main__":
    main()
