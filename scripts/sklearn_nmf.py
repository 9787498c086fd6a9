#!/usr/bin/env python3
"""scikit-learn's NMF of the offset layout R'(xi, d), as an outside anchor for make results.

    sklearn_nmf.py responses.h5 --like model-tsvd.h5 -o model-sklearn-nmf.h5 [--seed 1]

What a user without translucent would try: per colour channel, the N x K^2 matrix
A_c[i][d] = R'(xi, d)_c (entries whose exit point is outside the grid, and unmeasured points,
set to 0, as tsvd does) factored by sklearn.decomposition.NMF (coordinate descent, Frobenius
loss, no weights, no kernel divided out) into W (N x r) H (r x K^2). The rank r is that of the
tsvd model given with --like, which tsvd chose for equal storage: r (N + K^2) + r float32 per
channel, so the product is stored, and read by every tool, as a model-tsvd/1 file with S = 1
(its U and V are then not orthonormal; the root attribute "method" says "sklearn-nmf").

Writes atomically (a temporary file beside the output, then a rename) and a manifest beside it
(OUTPUT.json). Needs python3-numpy, python3-h5py and python3-sklearn (scripts/install-deps.sh).
"""
import argparse
import hashlib
import json
import os
import pathlib
import sys
import time
import warnings

PROG = "sklearn_nmf.py"


def fail(what, todo):
    sys.exit(f"{PROG}: error: {what}; {todo}")


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


def offset_layout(R, valid):
    """R [H][W][K][K][3] -> A [3][N][K*K] with entries outside the grid and unmeasured rows 0."""
    import numpy as np

    Hh, W, K = R.shape[0], R.shape[1], R.shape[2]
    rad = K // 2
    y = np.arange(Hh)[:, None, None, None]
    x = np.arange(W)[None, :, None, None]
    dy = np.arange(K)[None, None, :, None] - rad
    dx = np.arange(K)[None, None, None, :] - rad
    inside = (y + dy >= 0) & (y + dy < Hh) & (x + dx >= 0) & (x + dx < W)
    inside = inside & (valid[:, :, None, None] != 0)
    A = np.where(inside[..., None], R, 0).astype(np.float32)
    return np.ascontiguousarray(A.reshape(Hh * W, K * K, 3).transpose(2, 0, 1))


def main():
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0],
                                 epilog="Example: sklearn_nmf.py truth.h5 --like tsvd.h5 -o sk.h5")
    ap.add_argument("responses", type=pathlib.Path, help="responses.h5 (responses/1)")
    ap.add_argument("--like", required=True, type=pathlib.Path,
                    help="model-tsvd.h5 of the same responses: its rank r is used")
    ap.add_argument("-o", "--output", required=True, type=pathlib.Path)
    ap.add_argument("--seed", type=int, default=1, help="random_state of NNDSVDa (default 1)")
    ap.add_argument("--max-iter", type=int, default=1000,
                    help="coordinate-descent iterations at most (default 1000)")
    ap.add_argument("--tol", type=float, default=1e-4, help="sklearn's tolerance (default 1e-4)")
    ap.add_argument("-q", "--quiet", action="store_true")
    args = ap.parse_args()
    if args.max_iter < 1:
        fail(f"--max-iter {args.max_iter} must be at least 1", "pass a positive count")
    if not args.tol > 0:
        fail(f"--tol {args.tol} must be positive", "pass e.g. 1e-4")
    try:
        import h5py
        import numpy as np
        import sklearn
        from sklearn.decomposition import NMF
    except ImportError as e:
        fail(f"{e}", "install python3-numpy, python3-h5py and python3-sklearn "
             "(scripts/install-deps.sh)")

    start = time.monotonic()
    try:
        with h5py.File(args.like, "r") as f:
            if f.attrs.get("schema") != "model-tsvd/1":
                fail(f"'{args.like}' is not a tsvd model", "pass the model-tsvd.h5 of tsvd --match")
            attrs = {k: f.attrs[k] for k in f.attrs}
        with h5py.File(args.responses, "r") as f:
            if f.attrs.get("schema") != "responses/1":
                fail(f"'{args.responses}' is not responses/1", "pass a responses.h5 or truth.h5")
            R = f["responses"][...]
            valid = f["valid"][...] if "valid" in f else np.ones(R.shape[:2], np.uint8)
    except OSError as e:
        fail(f"cannot read: {e}", "check the file")
    Hh, W, K = R.shape[0], R.shape[1], R.shape[2]
    if (int(attrs["width"]), int(attrs["height"]), int(attrs["kernel_size"])) != (W, Hh, K):
        fail(f"'{args.like}' models another grid or kernel than '{args.responses}'",
             "pass the tsvd model of these responses")
    if not np.isfinite(R).all() or (R < 0).any():
        fail(f"'{args.responses}' holds NaN, Inf or negative values", "re-run extract-responses")
    r = int(attrs["rank"])
    A = offset_layout(R, valid)
    del R
    U = np.zeros((3, W * Hh, r), np.float32)
    V = np.zeros((3, r, K * K), np.float32)
    iterations, captured = [], []
    # sklearn warns when max_iter stops it; the manifest and the note say so instead.
    warnings.filterwarnings("ignore", message="Maximum number of iterations")
    for c in range(3):
        model = NMF(n_components=r, init="nndsvda", solver="cd", beta_loss="frobenius",
                    tol=args.tol, max_iter=args.max_iter, random_state=args.seed)
        U[c] = model.fit_transform(A[c])
        V[c] = model.components_
        iterations.append(int(model.n_iter_))
        total = float(np.square(A[c], dtype=np.float64).sum())
        resid = float(np.square(A[c] - U[c] @ V[c], dtype=np.float64).sum())
        captured.append(1.0 - resid / total if total > 0 else 1.0)
        if not args.quiet:
            stop = " (max-iter: not converged)" if model.n_iter_ >= args.max_iter else ""
            print(f"{PROG}: channel {c}: rank {r}, {model.n_iter_} iterations{stop}, "
                  f"residual {resid / total if total else 0:.3g} of the energy", file=sys.stderr)
    seconds = time.monotonic() - start

    out = args.output
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            for k, v in attrs.items():
                f.attrs[k] = v
            f.attrs["captured"] = np.array(captured, np.float64)
            f.attrs["method"] = "sklearn-nmf"
            f.create_dataset("U", data=U)
            f.create_dataset("S", data=np.ones((3, r), np.float32))
            f.create_dataset("V", data=V.reshape(3, r, K, K))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    factored = (U.size + 3 * r + V.size) * 4
    original = W * Hh * K * K * 3 * 4
    manifest = {
        "schema": "model-tsvd/1",
        "tool": f"{PROG} (scikit-learn)",
        "version": sklearn.__version__,
        "command": sys.argv,
        "params": {"rank": r, "seed": args.seed, "max_iter": args.max_iter, "tol": args.tol,
                   "init": "nndsvda", "solver": "cd", "beta_loss": "frobenius"},
        "inputs": [{"path": str(p), "hash": sha256(p)} for p in (args.responses, args.like)],
        "outputs": [{"path": str(out), "hash": sha256(out)}],
        "stats": {"method": "sklearn-nmf", "points": W * Hh, "rank": r, "iterations": iterations,
                  "converged": [n < args.max_iter for n in iterations],
                  "captured": captured, "factored_bytes": factored, "original_bytes": original,
                  "compression_ratio": factored / original},
        "timing": {"seconds": seconds},
        "rank": r,
        "kernel_size": K,
        "grid": [W, Hh],
        "roi": [int(v) for v in attrs["roi"]],
        "pixel_pitch_mm": float(attrs["pixel_pitch_mm"]),
    }
    mtmp = out.with_name(f".{out.name}.json.tmp{os.getpid()}")
    mtmp.write_text(json.dumps(manifest, indent=2) + "\n")
    os.replace(mtmp, out.with_name(out.name + ".json"))


if __name__ == "__main__":
    main()
