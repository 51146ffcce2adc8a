#!/usr/bin/python3
"""Cross-check evortho's PSNR and SSIM against scikit-image (issue 7).

Generates deterministic 8-bit test pairs, runs `evortho eval --same-grid
--json` on each and compares with
  skimage.metrics.peak_signal_noise_ratio(ref, test, data_range=255)
  skimage.metrics.structural_similarity(ref, test, gaussian_weights=True,
      sigma=1.5, use_sample_covariance=False, data_range=255)
Gray pairs check PSNR gray and SSIM; colour pairs check PSNR colour (evortho
computes SSIM on the gray image, so colour SSIM is not compared).
Tolerances: 0.01 dB and 0.001. Prints a Markdown table; exit 1 on a mismatch.

Usage: scripts/skimage_crosscheck.py [path/to/evortho]   (default $EVORTHO_CLI
or build/tools/evortho). Uses Debian's python3-skimage (/usr/bin/python3).
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import skimage
from PIL import Image
from scipy import ndimage
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

PSNR_TOL_DB = 0.01
SSIM_TOL = 0.001


def texture(rng, shape, sigmas=(1.0, 3.0, 8.0)):
    acc = np.zeros(shape, np.float64)
    for s in sigmas:
        n = ndimage.gaussian_filter(rng.standard_normal(shape), s)
        acc += (n - n.min()) / (n.max() - n.min())
    acc = (acc - acc.min()) / (acc.max() - acc.min())
    return np.clip(np.round(20 + 215 * acc), 0, 255).astype(np.uint8)


def degrade(rng, img, kind):
    f = img.astype(np.float64)
    if kind == "noise":
        f = f + rng.normal(0, 12, img.shape)
    elif kind == "blur":
        f = ndimage.gaussian_filter(f, (2.0, 2.0) + (0,) * (img.ndim - 2))
    elif kind == "shift":
        f = ndimage.shift(f, (1.5, -2.25) + (0,) * (img.ndim - 2), order=1, mode="nearest")
    elif kind == "contrast":
        f = 0.6 * f + 60
    elif kind == "dark":  # night-like: dark, noisy, clipped
        f = 0.15 * f + rng.normal(0, 6, img.shape)
    return np.clip(np.round(f), 0, 255).astype(np.uint8)


def run_evortho(cli, ref_path, test_path, json_path):
    subprocess.run([cli, "-q", "eval", test_path, "--reference", ref_path,
                    "--same-grid", "--json", json_path],
                   check=True, stdout=subprocess.DEVNULL)
    with open(json_path) as f:
        return json.load(f)["metrics"]


def main():
    cli = sys.argv[1] if len(sys.argv) > 1 else os.environ.get(
        "EVORTHO_CLI", os.path.join(os.path.dirname(__file__), "..", "build", "tools", "evortho"))
    rng = np.random.default_rng(20261212)
    rows, worst_psnr, worst_ssim = [], 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        cases = []
        for kind in ("noise", "blur", "shift", "contrast", "dark"):
            cases.append(("gray", kind, (157, 203)))
            cases.append(("colour", kind, (120, 171)))
        for i, (space, kind, shape) in enumerate(cases):
            full = shape + ((3,) if space == "colour" else ())
            ref = texture(rng, full)
            test = degrade(rng, ref, kind)
            rp, tp, jp = (os.path.join(tmp, f"{i}_{n}") for n in ("ref.png", "test.png", "m.json"))
            Image.fromarray(ref).save(rp)
            Image.fromarray(test).save(tp)
            m = run_evortho(cli, rp, tp, jp)
            psnr_sk = peak_signal_noise_ratio(ref, test, data_range=255)
            if space == "gray":
                ssim_sk = structural_similarity(ref, test, gaussian_weights=True, sigma=1.5,
                                                use_sample_covariance=False, data_range=255)
                psnr_ev, ssim_ev = m["psnr_gray_db"], m["ssim"]
                d_ssim = abs(ssim_ev - ssim_sk)
                worst_ssim = max(worst_ssim, d_ssim)
            else:
                ssim_sk = ssim_ev = d_ssim = None
                psnr_ev = m["psnr_color_db"]
            d_psnr = abs(psnr_ev - psnr_sk)
            worst_psnr = max(worst_psnr, d_psnr)
            rows.append((space, kind, f"{shape[1]}x{shape[0]}", psnr_ev, psnr_sk, d_psnr,
                         ssim_ev, ssim_sk, d_ssim))

    def f(v, d):
        return "-" if v is None else f"{v:.{d}f}"

    print(f"scikit-image {skimage.__version__}, numpy {np.__version__}\n")
    print("| image | degradation | size | PSNR evortho [dB] | PSNR skimage [dB] | |diff| "
          "| SSIM evortho | SSIM skimage | |diff| |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {f(r[3], 4)} | {f(r[4], 4)} | {f(r[5], 6)} "
              f"| {f(r[6], 5)} | {f(r[7], 5)} | {f(r[8], 7)} |")
    ok = worst_psnr <= PSNR_TOL_DB and worst_ssim <= SSIM_TOL
    print(f"\nworst |PSNR diff| {worst_psnr:.2e} dB (tolerance {PSNR_TOL_DB}), "
          f"worst |SSIM diff| {worst_ssim:.2e} (tolerance {SSIM_TOL}): {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
