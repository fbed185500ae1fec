#!/usr/bin/env python3
"""PyTorch peer comparison for the CUDA backend, in one run on one GPU.

For N^3 Gaussian phantoms (the same Gaussians fvr uses, read from `fvr_bench_cuda --phantom N`)
this times, on the same device and in the same run:
  - a PyTorch FVR: pad + compensate + wrap (torch.roll), torch.fft.rfftn, the half-plane slice by
    grid_sample (trilinear) of the real and imaginary parts, torch.fft.irfft2, crop;
  - a PyTorch ray sum: grid_sample (trilinear, zero outside) at half-voxel steps along the rays;
  - our CUDA FVR and CUDA ray sum (`fvr_bench_cuda --peer`),
and prints times, the error of every method against the analytic projection (closed-form line
integrals of the Gaussians, computed here in numpy, float64), and the ratios.

    python3 bench/peer_torch.py --bench PATH/fvr_bench_cuda [--sizes 128,256,512] [--json FILE]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch


# ---- geometry (fvr's conventions, include/fvr/geometry.hpp) ---------------------------------

def rot_x(d):
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(d):
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(d):
    c, s = math.cos(math.radians(d)), math.sin(math.radians(d))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def az_el(az, el, roll=0.0):
    return rot_y(az) @ rot_x(el) @ rot_z(roll)


def euler_zyz(a, b, g):
    return rot_z(a) @ rot_y(b) @ rot_z(g)


# The views fvr_bench_cuda checks accuracy on.
ACCURACY_VIEWS = [az_el(30, 20), euler_zyz(200, 63, 11), az_el(73, -40, 15)]


def random_views(n, seed):
    rng = np.random.default_rng(seed)
    return [euler_zyz(360 * rng.random(), math.degrees(math.acos(2 * rng.random() - 1)),
                      360 * rng.random()) for _ in range(n)]


def good_fft_size(m):
    n = max(m, 2)
    n += n % 2
    while True:
        r = n
        for f in (2, 3, 5, 7):
            while r % f == 0:
                r //= f
        if r == 1:
            return n
        n += 2


def plan(n, pad=2.0):
    """Padded size, detector and inverse-FFT period as src/common/fourier_plan.cpp makes them
    (cubic volume, unit spacing, default centre and detector)."""
    p = good_fft_size(math.ceil(pad * n - 1e-9))
    c = n // 2
    far = max(abs(-0.5 - c), abs(n - 0.5 - c))
    r_max = math.sqrt(3) * far
    w = n
    need = 0.5 * w + r_max + 4.0
    m = good_fft_size(max(w, math.ceil(need - 1e-6)))
    return p, w, m


# ---- the analytic projection ------------------------------------------------------------------

def analytic(gaussians, r, w, h):
    """Line integrals of the Gaussians for view r on a w x h detector of unit pixels."""
    a = np.arange(w) - w // 2
    b = np.arange(h) - h // 2
    u, v, d = r[:, 0], r[:, 1], r[:, 2]
    pts = (a[None, :, None] * u[None, None, :] + b[:, None, None] * v[None, None, :])  # (h, w, 3)
    out = np.zeros((h, w))
    for g in gaussians:
        c = np.array(g["centre"])
        iv = 1.0 / np.array(g["sigma"]) ** 2
        wv = pts - c
        qd = np.sum(d * d * iv)
        qdw = np.sum(wv * (d * iv), axis=-1)
        t = -qdw / qd
        wp = wv + t[..., None] * d
        q = np.sum(wp * wp * iv, axis=-1)
        out += g["amplitude"] * math.sqrt(2 * math.pi / qd) * np.exp(-0.5 * q)
    return out


def sample_volume(gaussians, n, device):
    """The phantom at the voxel centres, (z, y, x), float64 -> float32 as fvr samples it."""
    x = (torch.arange(n, device=device, dtype=torch.float64) - n // 2)
    vol = torch.zeros((n, n, n), device=device, dtype=torch.float64)
    for g in gaussians:
        fx = torch.exp(-0.5 * ((x - g["centre"][0]) / g["sigma"][0]) ** 2)
        fy = torch.exp(-0.5 * ((x - g["centre"][1]) / g["sigma"][1]) ** 2)
        fz = torch.exp(-0.5 * ((x - g["centre"][2]) / g["sigma"][2]) ** 2)
        vol += g["amplitude"] * fz[:, None, None] * fy[None, :, None] * fx[None, None, :]
    return vol.float()


def rel_l2(a, ref):
    a = np.asarray(a, dtype=np.float64)
    return float(np.linalg.norm(a - ref) / np.linalg.norm(ref))


def time_cuda(fn, warmup=5, repeats=30):
    """Median and min milliseconds of fn() by CUDA events."""
    for _ in range(warmup):
        fn()
    torch.cuda.synchronize()
    ms = []
    for _ in range(repeats):
        e0, e1 = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        e0.record()
        fn()
        e1.record()
        e1.synchronize()
        ms.append(e0.elapsed_time(e1))
    ms.sort()
    return ms[len(ms) // 2], ms[0]


# ---- PyTorch FVR --------------------------------------------------------------------------------

class TorchFvr:
    """Trilinear FVR at pad 2 with sinc^2 compensation, in the conventions of fvr."""

    def __init__(self, vol, n, device):
        self.n, self.device = n, device
        self.p, self.w, self.m = plan(n)
        p, c = self.p, n // 2
        self.hu = self.m // 2 + 1

        def prepare():
            i = torch.arange(n, device=device, dtype=torch.float64)
            s = torch.special.sinc((i - c) / p)
            wt = (1.0 / (s * s)).float()  # trilinear's transform is sinc^2
            padded = torch.zeros((p, p, p), device=device, dtype=torch.float32)
            padded[:n, :n, :n] = vol * wt[:, None, None] * wt[None, :, None] * wt[None, None, :]
            padded = torch.roll(padded, shifts=(-c, -c, -c), dims=(0, 1, 2))  # centre at 0
            f = torch.fft.rfftn(padded)  # (z, y, x/2 + 1)
            f = torch.fft.fftshift(f, dim=(0, 1))  # zero frequency at p/2 along z and y
            return torch.stack((f.real, f.imag)).unsqueeze(0).contiguous()  # (1, 2, z, y, x)

        self.prepare = prepare
        self.spec = prepare()
        # Image geometry shared by every view.
        m, hu = self.m, self.hu
        q = torch.arange(m, device=device)
        qc = torch.where(q < m // 2, q, q - m).to(torch.float32)
        pp = torch.arange(hu, device=device, dtype=torch.float32)
        self.pq = (pp[None, :], qc[:, None])
        rows = (torch.arange(self.w, device=device) - self.w // 2) % m
        self.rows, self.cols = rows, rows.clone()
        self.scale = 1.0 / (m * m)

    def grid(self, rs):
        """Sampling grid (1, views, m, hu, 3) in grid_sample's normalised coordinates, and the
        conjugation mask for samples read from the mirrored half."""
        p = self.p
        rt = torch.tensor(np.stack(rs), device=self.device, dtype=torch.float32)  # (v, 3, 3)
        k = p / self.m  # grid units per slice sample (unit pixels, unit spacing)
        pp, qc = self.pq
        g = k * (pp[None, ..., None] * rt[:, None, None, :, 0] + qc[None, ..., None] * rt[:, None, None, :, 1])
        neg = g[..., 0] < 0
        g = torch.where(neg[..., None], -g, g)
        ix = g[..., 0] / (p // 2) * 2 - 1  # x index 0 .. p/2 -> [-1, 1]
        iy = (g[..., 1] + p // 2) / (p - 1) * 2 - 1
        iz = (g[..., 2] + p // 2) / (p - 1) * 2 - 1
        return torch.stack((ix, iy, iz), dim=-1).unsqueeze(0), neg

    def render(self, rs, grid=None):
        if grid is None:
            grid = self.grid(rs)
        gr, neg = grid
        s = torch.nn.functional.grid_sample(self.spec, gr, mode="bilinear", padding_mode="zeros",
                                            align_corners=True)[0]  # (2, v, m, hu)
        im = torch.where(neg, -s[1], s[1])
        sl = torch.complex(s[0], im)
        img = torch.fft.irfft2(sl, s=(self.m, self.m), norm="forward") * self.scale
        return img[:, self.rows][:, :, self.cols]  # (v, h, w)


def torch_raysum(vol, n, rs, step=0.5, chunk=128):
    """Trilinear ray sum (zero outside) at `step`-voxel spacing, midpoint rule over the slab."""
    device = vol.device
    c = n // 2
    w = n
    t_max = math.sqrt(3) * (n / 2 + 1)
    k = torch.arange(-math.ceil(t_max / step), math.ceil(t_max / step), device=device,
                     dtype=torch.float32)
    ts = (k + 0.5) * step
    a = torch.arange(w, device=device, dtype=torch.float32) - w // 2
    v5 = vol[None, None]
    outs = []
    for r in rs:
        rt = torch.tensor(r, device=device, dtype=torch.float32)
        o = (a[None, :, None] * rt[None, None, :, 0] + a[:, None, None] * rt[None, None, :, 1]) + c
        acc = torch.zeros((w, w), device=device)
        for i in range(0, len(ts), chunk):
            t = ts[i:i + chunk]
            pts = o[None] + t[:, None, None, None] * rt[None, None, None, :, 2]  # (s, h, w, 3)
            g = pts / (n - 1) * 2 - 1  # (x, y, z) order matches grid_sample's (W, H, D)
            acc += torch.nn.functional.grid_sample(v5, g[None], mode="bilinear",
                                                   padding_mode="zeros",
                                                   align_corners=True)[0, 0].sum(0)
        outs.append(acc * step)
    return torch.stack(outs)


# ---- the run ----------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", required=True, help="path of fvr_bench_cuda")
    ap.add_argument("--sizes", default="128,256,512")
    ap.add_argument("--json", default="")
    ap.add_argument("--batch", type=int, default=64, help="views per PyTorch batch")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    device = torch.device("cuda")
    name = torch.cuda.get_device_name(0)
    print(f"peer_torch: {name}, torch {torch.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}", flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        ours_path = os.path.join(tmp, "ours.json")
        t0 = time.time()
        proc = subprocess.run([args.bench, "--peer", args.sizes, "--repeats", "100", "--json", ours_path],
                              capture_output=True, text=True)
        print(proc.stdout[-4000:], flush=True)
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            sys.exit(f"fvr_bench_cuda --peer failed ({proc.returncode})")
        ours = {s["n"]: s for s in json.load(open(ours_path))["sizes"]}
        print(f"(our benchmark took {time.time() - t0:.1f} s)", flush=True)

    results = []
    for n in sizes:
        ph = json.loads(subprocess.run([args.bench, "--phantom", str(n)], capture_output=True,
                                       text=True, check=True).stdout)
        gs = ph["gaussians"]
        vol = sample_volume(gs, n, device)
        refs = [analytic(gs, r, n, n) for r in ACCURACY_VIEWS]

        fvr = TorchFvr(vol, n, device)
        prep_ms, prep_min = time_cuda(lambda: fvr.prepare(), warmup=1, repeats=3)
        err = max(rel_l2(img.cpu().numpy(), ref) for img, ref in
                  zip(fvr.render(ACCURACY_VIEWS), refs))
        views = random_views(64, n)
        one = [views[i:i + 1] for i in range(len(views))]
        it = iter(range(10 ** 9))
        single_ms, single_min = time_cuda(lambda: fvr.render(one[next(it) % len(one)]))
        b = args.batch if n <= 256 else max(8, args.batch // 4)
        bviews = random_views(b, n + 1)
        gridb = fvr.grid(bviews)
        batch_ms, _ = time_cuda(lambda: fvr.render(bviews, gridb), warmup=2, repeats=10)
        del fvr
        torch.cuda.empty_cache()

        ray_imgs = torch_raysum(vol, n, ACCURACY_VIEWS)
        ray_err = max(rel_l2(img.cpu().numpy(), ref) for img, ref in zip(ray_imgs, refs))
        ray_ms, _ = time_cuda(lambda: torch_raysum(vol, n, [views[0]]), warmup=1, repeats=3)
        del vol
        torch.cuda.empty_cache()

        o = ours[n]
        row = {
            "n": n,
            "torch_prepare_ms": prep_ms,
            "torch_fvr_view_ms": single_ms,
            "torch_fvr_batch_ms_per_view": batch_ms / b,
            "torch_batch": b,
            "torch_fvr_error": err,
            "torch_ray_ms": ray_ms,
            "torch_ray_error": ray_err,
            "ours_prepare_ms": o["prepare_ms"]["median"] + o["fft3d_ms"]["median"],
            "ours_view_ms": o["view_device_ms"]["median"],
            "ours_view_wall_ms": o["view_wall_ms"]["median"],
            "ours_batch_ms_per_view": o["batch_wall_ms_per_view"]["median"],
            "ours_error": o["error"],
            "ours_ray_ms": o["ray_ms"]["median"],
            "ours_ray_error": o["ray_error"],
        }
        results.append(row)
        print(f"N={n} done", flush=True)

    print(f"\nPeer comparison on {name} (times in ms, median; error = rel L2 vs analytic)")
    hdr = ["N", "method", "prepare", "one view", "batched/view", "error"]
    print("  {:>5} {:<28} {:>10} {:>10} {:>13} {:>10}".format(*hdr))
    for r in results:
        print("  {:>5} {:<28} {:>10.2f} {:>10.4f} {:>13.5f} {:>10.2e}".format(
            r["n"], "PyTorch FVR (trilinear)", r["torch_prepare_ms"], r["torch_fvr_view_ms"],
            r["torch_fvr_batch_ms_per_view"], r["torch_fvr_error"]))
        print("  {:>5} {:<28} {:>10.2f} {:>10.4f} {:>13.5f} {:>10.2e}".format(
            r["n"], "fvr CUDA FVR (trilinear)", r["ours_prepare_ms"], r["ours_view_ms"],
            r["ours_batch_ms_per_view"], r["ours_error"]))
        print("  {:>5} {:<28} {:>10} {:>10.3f} {:>13} {:>10.2e}".format(
            r["n"], "PyTorch ray sum (0.5 vox)", "-", r["torch_ray_ms"], "-", r["torch_ray_error"]))
        print("  {:>5} {:<28} {:>10} {:>10.3f} {:>13} {:>10.2e}".format(
            r["n"], "fvr CUDA ray sum (0.5 vox)", "-", r["ours_ray_ms"], "-", r["ours_ray_error"]))
    print("\nRatios (PyTorch time / fvr time; ray sum / FVR within each)")
    print("  {:>5} {:>12} {:>12} {:>12} {:>12} {:>14} {:>14}".format(
        "N", "prepare", "one view", "batched", "ray sum", "torch ray/FVR", "fvr ray/FVR"))
    for r in results:
        print("  {:>5} {:>12.1f} {:>12.1f} {:>12.1f} {:>12.1f} {:>14.1f} {:>14.1f}".format(
            r["n"], r["torch_prepare_ms"] / r["ours_prepare_ms"],
            r["torch_fvr_view_ms"] / r["ours_view_ms"],
            r["torch_fvr_batch_ms_per_view"] / r["ours_batch_ms_per_view"],
            r["torch_ray_ms"] / r["ours_ray_ms"], r["torch_ray_ms"] / r["torch_fvr_view_ms"],
            r["ours_ray_ms"] / r["ours_view_ms"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": name, "torch": torch.__version__, "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
