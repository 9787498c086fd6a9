#!/usr/bin/python3
"""Rd(xi, xo) of a translucent model, from Python: h5py and numpy, nothing of translucent's.

    rd.py MODEL.h5 XI YI                       the response of lit point (XI, YI): its K x K
                                               window of exit points, RGB, printed as a summary
    rd.py MODEL.h5 XI YI --xo XO YO            one value, Rd((XI, YI), (XO, YO)) per channel
    rd.py MODEL.h5 XI YI --light light.png     also write the one-pixel projection that makes
                                               relight render exactly this response
    rd.py MODEL.h5 XI YI --relit relit.exr     compare the window with relight's rendering of
                                               that projection (exit 1 when they differ)

MODEL is a model-nmf/1 (nmf), model-knmf/1 (knmf) or model-svdga/1 (svd-ga) file; the formulas
are docs/formats.md's. Points are grid coordinates, (0, 0) the top-left grid point. Values are
per texel, as in responses.h5: the fraction of the light entering texel xi that leaves through
texel xo.
"""
import argparse
import os
import sys

import h5py
import numpy as np


def attr(f, name):
    v = f.attrs[name]
    return v.decode() if isinstance(v, bytes) else v


def window_nmf(f, xi, yi):
    """Peers et al.: (sum_t F[c][i][t] H[c][t][o] (V[c][t][d])) g_label(i)(d)[c], on the grid."""
    W, H, K = int(attr(f, "width")), int(attr(f, "height")), int(attr(f, "kernel_size"))
    h = K // 2
    i = yi * W + xi
    label = int(f["labels"][yi, xi])
    out = np.zeros((K, K, 3))
    if label < 0:
        return out
    F = f["F"][:, i, :]                # [3][T]
    Hm = f["H"]                        # [3][T][N]
    g = f["kernels"][label]            # [K][K][3]
    V = f["V"][()] if "V" in f else None  # [3][T][K][K], knmf only
    for dy in range(-h, h + 1):
        for dx in range(-h, h + 1):
            xo, yo = xi + dx, yi + dy
            if not (0 <= xo < W and 0 <= yo < H):
                continue  # outside the grid: no H column, modelled as 0
            ho = Hm[:, :, yo * W + xo]  # [3][T]
            terms = F * ho
            if V is not None:
                terms = terms * V[:, :, dy + h, dx + h]
            out[dy + h, dx + h] = terms.sum(axis=1) * g[dy + h, dx + h]
    return out


def inverse(t, transform, genes, channel_max, c, dx, dy):
    """svd-ga's inverse transformation of channel c at offset (dx, dy) (docs/svd-ga.md)."""
    if transform == 1:
        return genes[c] * np.expm1(t)
    if transform == 2:
        return genes[1] * genes[0] * np.expm1(t - np.log(genes[0]))
    if transform == 3:
        if np.hypot(dx, dy) <= genes[3 + c]:
            return t * channel_max[c]
        return genes[c] * channel_max[c] * np.expm1(t)
    return t


def window_svdga(f, xi, yi):
    """Kurt et al.: inverse_c,d(sum_j s[c][j] f[c][j][i] v[c][j][d])."""
    W, K = int(attr(f, "width")), int(attr(f, "kernel_size"))
    h = K // 2
    i = yi * W + xi
    out = np.zeros((K, K, 3))
    if not f["valid"][yi, xi]:
        return out
    s, fi, v = f["s"][()], f["f"][:, :, i], f["v"][()]  # [3][J], [3][J], [3][J][K*K]
    transform = int(attr(f, "transform_id"))
    genes = np.asarray(f.attrs["chromosome"], dtype=float) if transform else None
    channel_max = np.asarray(f.attrs["channel_max"], dtype=float)
    t = np.einsum("cj,cj,cjd->cd", s, fi, v.astype(float))  # [3][K*K]
    for dy in range(-h, h + 1):
        for dx in range(-h, h + 1):
            for c in range(3):
                out[dy + h, dx + h, c] = inverse(t[c, (dy + h) * K + dx + h], transform, genes, channel_max, c, dx, dy)
    return out


def window(path, xi, yi):
    with h5py.File(path, "r") as f:
        schema = attr(f, "schema")
        W, H = int(attr(f, "width")), int(attr(f, "height"))
        if not (0 <= xi < W and 0 <= yi < H):
            sys.exit(f"rd.py: error: point ({xi}, {yi}) is outside the {W} x {H} grid; pick 0 <= x < {W}, 0 <= y < {H}")
        if schema in ("model-nmf/1", "model-knmf/1"):
            return schema, W, H, window_nmf(f, xi, yi)
        if schema == "model-svdga/1":
            return schema, W, H, window_svdga(f, xi, yi)
        sys.exit(f"rd.py: error: {path!r} is {schema!r}; pass a model-nmf, model-knmf or model-svdga file")


def main():
    ap = argparse.ArgumentParser(description="Rd(xi, xo) of a translucent model (docs/python.md)")
    ap.add_argument("model")
    ap.add_argument("xi", type=int)
    ap.add_argument("yi", type=int)
    ap.add_argument("--xo", type=int, nargs=2, metavar=("XO", "YO"))
    ap.add_argument("--light", help="write the one-pixel projection (PNG, grid size) for relight --fit resize")
    ap.add_argument("--relit", help="relight's EXR of that projection: compare it with the window")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="largest relative difference (default 1e-5)")
    a = ap.parse_args()
    if not os.path.isfile(a.model):
        sys.exit(f"rd.py: error: {a.model!r} does not exist; pass a model file")

    schema, W, H, win = window(a.model, a.xi, a.yi)
    K = win.shape[0]
    h = K // 2
    if a.xo:
        dx, dy = a.xo[0] - a.xi, a.xo[1] - a.yi
        value = win[dy + h, dx + h] if abs(dx) <= h and abs(dy) <= h else np.zeros(3)
        print(f"Rd(({a.xi}, {a.yi}), ({a.xo[0]}, {a.xo[1]})) = R {value[0]:.6g} G {value[1]:.6g} B {value[2]:.6g}")
    else:
        print(f"{schema}: lit point ({a.xi}, {a.yi}), K = {K}: albedo in the window "
              f"R {win[..., 0].sum():.6g} G {win[..., 1].sum():.6g} B {win[..., 2].sum():.6g}, "
              f"peak R {win[h, h, 0]:.6g} G {win[h, h, 1]:.6g} B {win[h, h, 2]:.6g}")

    if a.light:
        from PIL import Image
        light = np.zeros((H, W, 3), dtype=np.uint8)
        light[a.yi, a.xi] = 255  # sRGB 255 decodes to linear 1: the rendering is Rd itself
        Image.fromarray(light).save(a.light)

    if a.relit:
        os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
        import cv2
        img = cv2.imread(a.relit, cv2.IMREAD_UNCHANGED)
        if img is None or img.shape != (H, W, 3):
            sys.exit(f"rd.py: error: {a.relit!r} is not a {W} x {H} RGB EXR; pass relight's output for this model")
        rendered = img[..., ::-1].astype(float)  # OpenCV reads BGR
        expected = np.zeros((H, W, 3))
        for dy in range(-h, h + 1):
            for dx in range(-h, h + 1):
                xo, yo = a.xi + dx, a.yi + dy
                if 0 <= xo < W and 0 <= yo < H:
                    expected[yo, xo] = win[dy + h, dx + h]
        scale = max(np.abs(expected).max(), 1e-30)
        diff = np.abs(rendered - expected).max() / scale
        print(f"against {a.relit}: largest difference {diff:.3g} of the peak (tolerance {a.tolerance:g})")
        if diff > a.tolerance:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
