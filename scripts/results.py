#!/usr/bin/env python3
"""Writes docs/results.md, results.json and the curve's PNG from scripts/results.mk's files.

    results.py --preset paper --dir out/results/paper [--bench bench-nmf.txt] \
        --curve "marble-T32-C1 ..." --json docs/results.json --plot docs/results-curve.png \
        -o docs/results.md marble-T16-C1 checker4-T20-C10 ...

Each run folder holds, per method, METHOD.eval.json (sss-eval --json) and the manifests of every
step (their "stats" and "timing"). Every figure of the documents comes from those files or from
bench_nmf's report; only the papers' tables are transcribed, and labelled as theirs. The plot
needs matplotlib (python3-matplotlib); the rest is the standard library.
"""
import argparse
import json
import math
import os
import pathlib
import re
import statistics
import sys

# Peers et al. 2006, Table 1, as printed (kernel size K, terms T, clusters C, original and
# factored size, ratio, relative error min / avg / max); the catalogue material that stands for
# each sample, where there is one.
PAPER_TABLE = [
    ("Candle (red and yellow wax) (a)", "candle", "212 x 154", 49, 12, 10, "898 MB", "13 MB", "1/69", (0.002, 0.031, 0.050)),
    ("White and green marble (4 x 4) (b)", "checker4", "277 x 277", 39, 20, 10, "1.4 GB", "39 MB", "1/37", (0.003, 0.010, 0.060)),
    ("White and green marble (8 x 8)", "checker8", "222 x 222", 39, 8, 10, "859 MB", "12 MB", "1/72", (0.003, 0.019, 0.094)),
    ("Vertical lines (white onyx) (c)", "onyx-lines", "229 x 229", 39, 20, 10, "914 MB", "26 MB", "1/35", (0.004, 0.017, 0.100)),
    ("Cracked material (crystal onyx) (d)", "crystal-cracks", "270 x 260", 45, 12, 5, "1.6 GB", "22 MB", "1/74", (0.011, 0.040, 0.560)),
    ("Marble (close up)", "marble", "128 x 128", 39, 16, 1, "286 MB", "6.6 MB", "1/43", (0.006, 0.013, 0.056)),
    ("Densely veined marble", "", "213 x 211", 29, 8, 10, "433 MB", "9.9 MB", "1/44", (0.003, 0.096, 0.163)),
    ("Slightly veined marble", "", "207 x 207", 29, 20, 1, "413 MB", "21.0 MB", "1/19", (0.001, 0.005, 0.024)),
]
# The range of the average relative error over their samples.
PAPER_AVG_RANGE = (0.005, 0.096)
# Kurt et al., Table 2, as printed: resolution, kernel, original size, K, factored size, ratio,
# RMSE; the catalogue material that stands for the sample, where there is one.
KURT_TABLE = [
    ("Chessboard (4x4)", "checker4", "277 x 277", 39, "2.61 GB", 5, "8.96 MB", "1/298", 0.0229),
    ("Chessboard (8x8)", "checker8", "222 x 222", 39, "1.68 GB", 5, "5.82 MB", "1/296", 0.0421),
    ("Marble (close up)", "marble", "128 x 128", 39, "570 MB", 5, "2.05 MB", "1/278", 0.0268),
    ("Densely veined marble", "", "213 x 211", 39, "1.53 GB", 5, "5.32 MB", "1/295", 0.0568),
    ("Artificial stone", "", "108 x 108", 35, "327 MB", 5, "1.48 MB", "1/222", 0.0340),
    ("Blue wax", "", "88 x 232", 35, "572 MB", 5, "2.48 MB", "1/231", 0.0192),
    ("Jade", "", "260 x 260", 35, "1.85 GB", 5, "7.88 MB", "1/240", 0.0398),
    ("Yellow wax", "", "110 x 110", 39, "421 MB", 5, "1.56 MB", "1/270", 0.0225),
]
# The methods of a run, by file stem, with the names the documents use; ours first.
METHODS = [("knmf", "knmf"), ("nmf", "nmf"), ("svdga", "svd-ga"), ("tsvd", "tsvd"),
           ("sklearn-nmf", "sklearn-nmf")]
OURS = "knmf"
# Equal storage: a model within this fraction of the nmf model's bytes.
STORAGE_TOLERANCE = 0.03


def load(path):
    with open(path) as f:
        return json.load(f)


def timing(path):
    """Seconds of the step whose manifest is `path` (0 when it is missing)."""
    p = pathlib.Path(path)
    if not p.exists():
        return 0.0
    return float(load(p).get("timing", {}).get("seconds", 0.0))


def errors_text(e):
    return f"{e['min']:.3f} / {e['avg']:.3f} / {e['max']:.3f}"


def duration_text(s):
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class Method:
    """One model of a run: its evaluation, its manifest, its size in terms (or rank)."""

    def __init__(self, d, stem, name):
        self.stem, self.name = stem, name
        try:
            self.eval = load(d / f"{stem}.eval.json")
            self.manifest = load(d / f"{stem}.h5.json")
        except (OSError, ValueError) as e:
            sys.exit(f"results.py: error: {e}; run the catalogue first (make results)")
        st = self.manifest.get("stats", {})
        self.size = self.manifest.get("terms", self.manifest.get("rank", st.get("rank")))
        self.seconds = float(self.manifest.get("timing", {}).get("seconds", 0.0))
        self.eval_seconds = timing(d / f"{stem}-errors.exr.json")
        self.stats = st
        e = self.eval
        self.rel = e["relative_error"]["avg"]
        self.relight = e["relighting"]["mean"]
        self.negative = e["negative"]["fraction"]
        self.bytes = e["factored_bytes"]
        self.ratio = e["ratio"]

    @property
    def iterations(self):
        """How far the fit ran, as text: iterations (and whether it converged), or the search."""
        st = self.stats
        if self.stem == "svdga":
            return f"{st.get('generations', '-')} gen., {st.get('evaluations', '-')} eval."
        if self.stem == "sklearn-nmf":
            its = st.get("iterations", [])
            conv = st.get("converged", [])
            return "/".join(str(i) for i in its) + ("" if all(conv) else " (max)")
        if self.stem == "tsvd":
            return "exact"
        if "iterations" in st:
            return f"{st['iterations']}" + ("" if st.get("converged") else " (max)")
        return "-"


class Run:
    def __init__(self, folder, name):
        m = re.fullmatch(r"(.+)-T(\d+)-C(\d+)", name)
        if not m:
            sys.exit(f"results.py: error: run name {name!r} is not MATERIAL-T<terms>-C<clusters>")
        self.name, self.material = name, m.group(1)
        self.terms, self.clusters = int(m.group(2)), int(m.group(3))
        d = folder / name
        self.methods = {stem: Method(d, stem, label) for stem, label in METHODS}
        self.seconds = {
            "truth": timing(folder / f"truth-{self.material}.h5.json"),
            "cluster": timing(d / "clusters.h5.json"),
        }

    def m(self, stem):
        return self.methods[stem]

    @property
    def gain(self):
        """tsvd's average relative error over nmf's: > 1 when dividing out g wins."""
        a, b = self.m("nmf").rel, self.m("tsvd").rel
        return b / a if a > 0 else math.inf

    def storage_gap(self, stem):
        """The model's bytes against nmf's, as a signed fraction."""
        return self.m(stem).bytes / self.m("nmf").bytes - 1

    def standing(self):
        """Our method against each other one on the two metrics: (losses, notes)."""
        ours = self.m(OURS)
        losses = []
        for stem, label in METHODS:
            if stem == OURS:
                continue
            o = self.m(stem)
            if o.rel <= ours.rel:
                losses.append(f"{label}'s per-response error {o.rel:.3g} <= {ours.rel:.3g}")
            if o.relight <= ours.relight:
                losses.append(f"{label}'s relighting error {o.relight:.3g} <= {ours.relight:.3g}")
        if ours.negative > 0:
            losses.append(f"negative Rd in {ours.negative:.2g} of the entries")
        return losses


def psnr_text(e):
    return "inf" if e["psnr_db"] is None else f"{e['psnr_db']:.1f}"


def settings(runs, args):
    e = runs[0].m("nmf").eval
    grid = "x".join(str(v) for v in e["grid"])
    svdga = args.svdga.strip() or "the defaults"
    return [
        "## Settings",
        "",
        f"- Preset `{args.preset}` of the rig-sim catalogue (`examples/materials/*.json`): "
        f"{grid} points, K = {e['kernel_size']}, {e['original_bytes'] / 1e6:.1f} MB of "
        "responses per material (N K^2 3 float32), ground truth from `rig-sim truth`.",
        f"- nmf (Peers et al. 2006): `--terms T`, {args.iterations} iterations at most (default "
        f"scheme and tolerance), `--seed {args.seed}` for nmf and cluster; "
        "C = 1 is one kernel of every point (the mean response, Peers' marble close-up); "
        "C > 1 takes the clusters and kernels of `cluster --clusters C` (defaults). Its model "
        "sets the run's storage; every other method takes the most terms (or rank) that fit in it.",
        f"- knmf (ours, docs/knmf.md): `--match nmf.h5`, the same clusters, {args.knmf_iterations} "
        "sweeps at most (block coordinate descent with extrapolation) after its 50-iteration nmf "
        "start, defaults otherwise (alpha 0.6, responses balanced); the `fit` column says whether "
        "it met the tolerance within that budget, and docs/knmf.md how far the metrics still "
        "move after it.",
        f"- svd-ga (Kurt et al.): `--match nmf.h5`, transform ID3 searched by pagmo's sga with "
        f"{svdga}; K (N + 1 + K^2) float32 per channel.",
        "- tsvd: `tsvd --match nmf.h5`, per channel the best rank-r approximation of the "
        "N x K^2 matrix R'(xi, d) with r the largest rank whose float32 storage "
        "(3 (r (N + K^2) + r) values) is no more than the nmf model's. "
        "Entries whose exit point is outside the grid are set to 0 before the SVD.",
        f"- sklearn-nmf (the outside anchor): scikit-learn's `NMF` (coordinate descent, Frobenius "
        f"loss, NNDSVDa start, tol 1e-4, at most {args.sklearn_iterations} iterations) of the same "
        "N x K^2 matrix per channel at tsvd's rank: what a user without translucent would run "
        "(scripts/sklearn_nmf.py; stored as a model-tsvd/1 file with S = 1).",
        "- Every model is scored by `sss-eval` against the truth over the measured support (exit "
        "point inside the grid): the relative error per response `||R_i - R~_i|| / ||R_i||` over "
        "all three channels (the norm ratio; `Peers sq.` is the squared reading, docs/formats.md), "
        "the relighting error (relative L2 of the relit image) under white light, stripes of "
        "period 2 and 8 projector pixels, a checkerboard (`checker-8`) and a photograph "
        "(examples/projections/astronaut.png) and their mean, PSNR with the largest reference "
        "value as the peak, and the fraction of negative values in the model's Rd. The metric "
        "pair that decides (per-response average and relighting mean) was fixed before the runs.",
        "",
    ]


def quality(runs):
    out = [
        "## Quality at equal storage",
        "",
        "Measured here, against the ground truth. `rel. error`: per response, min / avg / max "
        "over the points; `Peers sq.`: the average of its square; `relight`: mean over the five "
        "projections; `neg.`: fraction of the model's Rd entries below 0. `size` is nmf's and "
        "knmf's T, svd-ga's K, tsvd's and sklearn-nmf's rank r (per channel); `vs nmf` the "
        "model's bytes against nmf's; `fit` how far the fit ran (iterations, `(max)` when the "
        "budget stopped it before the tolerance).",
        "",
        "| run | method | size | bytes | ratio | vs nmf | rel. error | Peers sq. | relight | "
        "PSNR (dB) | neg. | fit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        for stem, label in METHODS:
            m = r.m(stem)
            e = m.eval
            name = f"**{label}**" if stem == OURS else label
            out.append(
                f"| {r.name} | {name} | {m.size} | {m.bytes:,} | {e['ratio_text']} | "
                f"{100 * r.storage_gap(stem):+.1f}% | {errors_text(e['relative_error'])} | "
                f"{e['relative_error_squared']['avg']:.3g} | {m.relight:.3g} | {psnr_text(e)} | "
                f"{m.negative:.2g} | {m.iterations} |"
            )
    return out + [""]


def relighting(runs):
    names = [p["name"] for p in runs[0].m("nmf").eval["relighting"]["projections"]]
    out = [
        "## Relighting, per projection",
        "",
        "Relative L2 error of the image relit from the model against the one relit from the "
        "truth, per projection (sss-eval's `relighting`; `--relight-dir` writes the images).",
        "",
        "| run | method | " + " | ".join(names) + " | mean |",
        "|---|---|" + "---|" * (len(names) + 1),
    ]
    for r in runs:
        for stem, label in METHODS:
            m = r.m(stem)
            vals = {p["name"]: p["relative_error"] for p in m.eval["relighting"]["projections"]}
            out.append(f"| {r.name} | {label} | "
                       + " | ".join(f"{vals[n]:.5f}" for n in names) + f" | {m.relight:.5f} |")
    return out + [""]


def verdict(runs):
    ours = [r for r in runs if not r.standing()]
    within = [r for r in runs if abs(r.storage_gap(OURS)) <= STORAGE_TOLERANCE]
    lines = ["## Verdict", ""]
    if len(ours) == len(runs):
        lines.append(f"**knmf is ahead of nmf, svd-ga, tsvd and sklearn-nmf on both metrics in all "
                     f"{len(runs)} runs**, with no negative Rd (computed from the tables below).")
    else:
        lines.append(f"**knmf is ahead of every other method on both metrics in {len(ours)} of "
                     f"{len(runs)} runs** (computed from the tables below); where it is not:")
        lines.append("")
        for r in runs:
            losses = r.standing()
            if losses:
                lines.append(f"- {r.name}: " + "; ".join(losses) + ".")
    def ahead(r, metric):
        ours = getattr(r.m(OURS), metric)
        return all(ours < getattr(r.m(stem), metric) for stem, _ in METHODS if stem != OURS)

    def best_other(r, metric):
        return min((r.m(stem) for stem, _ in METHODS if stem != OURS),
                   key=lambda m: getattr(m, metric)).name

    for metric, what in (("relight", "the mean relighting error"),
                         ("rel", "the average per-response error")):
        n = sum(ahead(r, metric) for r in runs)
        behind = [best_other(r, metric) for r in runs if not ahead(r, metric)]
        lines.append(f"- On {what} knmf is ahead of every other method in {n} of {len(runs)} runs"
                     + (" (the best where it is not: "
                        + ", ".join(f"{m} {behind.count(m)}x" for m in sorted(set(behind))) + ")"
                        if behind else "") + ".")
    lines += [
        "",
        "| run | knmf rel. error | best other (method) | knmf relight | best other (method) | "
        "knmf bytes vs nmf | standing |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        k = r.m(OURS)
        others = [r.m(stem) for stem, _ in METHODS if stem != OURS]
        br = min(others, key=lambda m: m.rel)
        bl = min(others, key=lambda m: m.relight)
        behind = [what for what, lost in (("per response", br.rel <= k.rel),
                                          ("relit", bl.relight <= k.relight)) if lost]
        standing = "ahead on both" if not behind else "behind " + " and ".join(behind)
        lines.append(f"| {r.name} | {k.rel:.3g} | {br.rel:.3g} ({br.name}) | {k.relight:.3g} | "
                     f"{bl.relight:.3g} ({bl.name}) | {100 * r.storage_gap(OURS):+.1f}% | "
                     f"{standing} |")
    lines.append("")
    gaps = ", ".join(f"{r.name} {100 * r.storage_gap(OURS):+.1f}%" for r in runs
                     if r not in within)
    lines.append(
        f"- Storage: knmf is within {100 * STORAGE_TOLERANCE:.0f}% of nmf's bytes in "
        f"{len(within)} of {len(runs)} runs"
        + (f"; smaller by more in {gaps} (a term of knmf costs 2N + K^2 floats per channel, one "
           "of nmf 2N, so at few terms the largest knmf that fits is a whole term short)"
           if gaps else "") + ". The other methods are at or below nmf's bytes.")
    gains = [r.gain for r in runs if math.isfinite(r.gain) and r.gain > 0]
    geo = math.exp(sum(math.log(g) for g in gains) / len(gains)) if gains else math.nan
    nmf_wins = [r for r in runs if r.gain > 1]
    lines.append(
        f"- Peers' division alone (nmf) against the plain truncated SVD on the per-response error: "
        f"nmf is ahead in {len(nmf_wins)} of {len(runs)} runs (tsvd's error is {geo:.2f}x nmf's, "
        "geometric mean); on the relighting error nmf is ahead in "
        f"{sum(r.m('nmf').relight < r.m('tsvd').relight for r in runs)} of {len(runs)}.")
    parts = []
    for stem in ("tsvd", "svdga"):
        neg = [r.m(stem).negative for r in runs if r.m(stem).negative > 0]
        label = dict(METHODS)[stem]
        parts.append(f"{label} in {len(neg)} of {len(runs)} runs"
                     + (f" (up to {max(neg):.2g} of the entries)" if neg else ""))
    lines.append("- Negative Rd: " + ", ".join(parts)
                 + "; nmf, knmf and sklearn-nmf cannot have any (non-negative factors).")
    lo, hi = PAPER_AVG_RANGE
    in_range = [r for r in runs if lo <= r.m("nmf").rel <= hi]
    lines.append(f"- nmf's average relative error lies within Peers' range ({lo} - {hi}) in "
                 f"{len(in_range)} of {len(runs)} runs.")
    return lines + [""]


def plot(curve, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), dpi=110)
    for stem, label in METHODS:
        pts = sorted((1 / r.m(stem).ratio, r.m(stem).rel, r.m(stem).relight) for r in curve)
        style = dict(marker="o", linewidth=2.4 if stem == OURS else 1.3)
        axes[0].plot([p[0] for p in pts], [p[1] for p in pts], label=label, **style)
        axes[1].plot([p[0] for p in pts], [p[2] for p in pts], label=label, **style)
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    xs = [1 / r.m(stem).ratio for r in curve for stem, _ in METHODS]
    ticks = [t for t in (10, 25, 50, 75, 100, 150, 250, 500, 1000)
             if min(xs) / 1.1 <= t <= max(xs) * 1.1]
    for ax, title in zip(axes, ("average relative error per response", "mean relighting error")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"1/{x:.0f}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("storage: factored / original bytes")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(METHODS), frameon=False)
    fig.suptitle(f"{curve[0].material}: error against compression "
                 f"(rig-sim truth, {'x'.join(str(v) for v in curve[0].m('nmf').eval['grid'])} points, "
                 f"K = {curve[0].m('nmf').eval['kernel_size']})")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, metadata={"Software": None})
    tmp.replace(path)


def curve_section(curve, plot_path, doc_path):
    if not curve:
        return []
    rel = pathlib.Path(plot_path).resolve().relative_to(pathlib.Path(doc_path).resolve().parent)
    out = [
        "## Error against compression",
        "",
        f"{curve[0].material} at {len(curve)} storage levels (nmf T = "
        + ", ".join(str(r.terms) for r in curve)
        + "), every method at or below nmf's bytes at each level and drawn at its own ratio."
        + (f" The densest level is 1/{round(1 / max(r.m('nmf').ratio for r in curve))}: a level "
           "nearer 1/20 (nmf T = 32 gives 1/24 on the paper-size marble) is added with "
           "RESULTS_CURVE, at the cost of knmf's time at that many terms."
           if max(r.m("nmf").ratio for r in curve) < 1 / 30 else ""),
        "",
        f"![error against compression]({rel})",
        "",
        "| nmf T | method | ratio | rel. error avg | relight mean |",
        "|---|---|---|---|---|",
    ]
    for r in curve:
        for stem, label in METHODS:
            m = r.m(stem)
            out.append(f"| {r.terms} | {label} | {m.eval['ratio_text']} | {m.rel:.4f} | "
                       f"{m.relight:.5f} |")
    return out + [""]


def paper_table():
    out = [
        "## Peers et al. 2006, Table 1 (the paper's figures, for reference; not measured here)",
        "",
        "Their measured samples, as printed in the paper (the OCR of the table reads the clusters "
        "of the first four rows as \"100\"; 10 fits the text). The catalogue material that "
        "imitates each sample is named; rig-sim's are smaller (see Settings). Metric reading: "
        "their \"relative error\" does not say whether it is the norm ratio or its square; the "
        "comparison here reads it as the norm ratio (`rel. error` above), the squared reading "
        "is `Peers sq.` (docs/formats.md).",
        "",
        "| sample | catalogue | resolution | K | T | C | original | factored | ratio | rel. error min / avg / max |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, mat, res, k, t, c, orig, fact, ratio, e in PAPER_TABLE:
        out.append(
            f"| {name} | {mat or '-'} | {res} | {k} | {t} | {c} | {orig} | {fact} | {ratio} | "
            f"{e[0]:.3f} / {e[1]:.3f} / {e[2]:.3f} |"
        )
    return out + [""]


def kurt_table():
    out = [
        "## Kurt et al., Table 2 (the paper's figures, for reference; not measured here)",
        "",
        "Their measured samples at K = 5 terms per channel, as printed. Metric reading: RMSE of "
        "the responses R_d' in their data's units, which the paper does not state; rig-sim's "
        "radiometric scale differs, so compare the ratios and the ranking, not the RMSE's "
        "magnitude (sss-eval reports the RMSE and PSNR with the largest reference value as the "
        "peak). Their ratio counts doubles: K (N + 1 + K^2) against N K^2 per channel, as ours.",
        "",
        "| sample | catalogue | resolution | kernel | original | K | factored | ratio | RMSE |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, mat, res, k, orig, terms, fact, ratio, rmse in KURT_TABLE:
        out.append(f"| {name} | {mat or '-'} | {res} | {k} x {k} | {orig} | {terms} | {fact} | "
                   f"{ratio} | {rmse:.4f} |")
    return out + [""]


def load_text(runs):
    """The machine's load over the fits, from their manifests (tools record the 1-minute load
    average when they start and end), else the load when this is written."""
    loads = [v for r in runs for stem, _ in METHODS
             for k, v in r.m(stem).manifest.get("timing", {}).items()
             if k in ("load_average_start", "load_average_end")]
    if loads:
        return (f"the 1-minute load average recorded by the fits' manifests: {min(loads):.1f} to "
                f"{max(loads):.1f}, median {statistics.median(loads):.1f}")
    return f"the load average when this was written: {', '.join(f'{v:.1f}' for v in os.getloadavg())}"


def time_table(runs):
    out = [
        "## Time on this machine",
        "",
        f"Seconds per step from the manifests' `timing` (wall clock, two cores; {load_text(runs)})."
        " The truth of a material is computed once and shared by its runs; knmf's time includes "
        "its nmf start.",
        "",
        "| run | truth | cluster | " + " | ".join(label for _, label in METHODS)
        + " | sss-eval (all) |",
        "|---|---|---|" + "---|" * (len(METHODS) + 1),
    ]
    total, seen = 0.0, set()
    for r in runs:
        s = r.seconds
        truth = s["truth"] if r.material not in seen else 0.0
        seen.add(r.material)
        fits = [r.m(stem).seconds for stem, _ in METHODS]
        evals = sum(r.m(stem).eval_seconds for stem, _ in METHODS)
        total += truth + s["cluster"] + sum(fits) + evals
        out.append(f"| {r.name} | {truth:.0f} | {s['cluster']:.0f} | "
                   + " | ".join(f"{v:.0f}" for v in fits) + f" | {evals:.0f} |")
    return out + ["", f"Total: {duration_text(total)} for {len(runs)} runs (without the benchmark).", ""]


def bench_section(path):
    text = pathlib.Path(path).read_text().splitlines()
    out = [
        "## Performance: bench_nmf",
        "",
        "From `build/bin/bench_nmf` (bench/nmf.cpp), run by `make results`; its report, "
        "reformatted. GFLOP/s count 2 N K^2 T flops per support product, 18 products per "
        "iteration; `%sgemm` compares with `cblas_sgemm` (n = 2048) measured in the same run on "
        "every core, `%sgCPU` per CPU-second; `/data` is the peak resident memory over the size "
        "of the responses.",
        "",
    ]
    header, rows, notes = None, [], []
    for line in text:
        if line.startswith("configuration"):
            header = ["configuration", "s/iteration", "CPU s/iteration", "GFLOP/s",
                      "GFLOP per CPU-s", "% of sgemm", "% of sgemm per CPU-s", "peak MB",
                      "peak / data"]
        elif header and re.match(r"^(tiled,|straightforward|streamed,)", line):
            name = line[:28].strip()
            rows.append([name] + line[28:].split())
        elif line.strip() and not line.startswith("writing "):
            notes.append(line.strip())
    head = [n for n in notes if not re.match(r"^(best tile|streamed \(|relative error)", n)]
    tail = [n for n in notes if n not in head]
    out += [f"- {re.sub(r'  +', ': ', n, count=1)}" for n in head] + [""]
    if header:
        out.append("| " + " | ".join(header) + " |")
        out.append("|" + "---|" * len(header))
        out += ["| " + " | ".join(r) + " |" for r in rows]
        out.append("")
    out += [f"- {n}" for n in tail] + [""]
    return out


def write_json(runs, path):
    rows = []
    for r in runs:
        for stem, label in METHODS:
            m = r.m(stem)
            rows.append({
                "material": r.material, "method": label, "ratio": m.ratio,
                "rel_error_avg": m.rel, "relight_error": m.relight,
                "negative_fraction": m.negative, "run": r.name, "nmf_terms": r.terms,
                "clusters": r.clusters, "size": m.size, "factored_bytes": m.bytes,
                "rel_error_min": m.eval["relative_error"]["min"],
                "rel_error_max": m.eval["relative_error"]["max"],
                "rel_error_squared_avg": m.eval["relative_error_squared"]["avg"],
                "psnr_db": m.eval["psnr_db"], "rmse": m.eval["rmse"],
                "relight": {p["name"]: p["relative_error"]
                            for p in m.eval["relighting"]["projections"]},
                "seconds": m.seconds,
            })
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(rows, indent=1) + "\n")
    tmp.replace(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", required=True)
    ap.add_argument("--dir", required=True, type=pathlib.Path)
    ap.add_argument("--iterations", type=int, required=True)
    ap.add_argument("--knmf-iterations", type=int, required=True)
    ap.add_argument("--sklearn-iterations", type=int, required=True)
    ap.add_argument("--svdga", default="", help="svd-ga's options beyond --match, as text")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bench")
    ap.add_argument("--catalogue", default="", help="every run of the preset, space-separated")
    ap.add_argument("--curve", default="", help="the runs of the curve, space-separated")
    ap.add_argument("--json", required=True, type=pathlib.Path)
    ap.add_argument("--plot", required=True, type=pathlib.Path)
    ap.add_argument("-o", "--output", required=True, type=pathlib.Path)
    ap.add_argument("runs", nargs="+")
    args = ap.parse_args()
    runs = [Run(args.dir, n) for n in args.runs]
    by_name = {r.name: r for r in runs}
    # The curve: its own runs and the main runs of the same material, by storage level.
    curve = [Run(args.dir, n) for n in args.curve.split()]
    if curve:
        material = curve[0].material
        curve = [r for r in curve if r.material == material and r.name not in by_name]
        curve += [r for r in runs if r.material == material]
        curve.sort(key=lambda r: r.terms)
    lines = [
        "# Results",
        "",
        "Generated by `make results` (scripts/results.mk, scripts/results.py) from the files it "
        f"wrote in `{args.dir}`; re-run it rather than editing this file (the same rows are in "
        f"`{args.json.name}`). Figures are measured on the rig-sim ground truth unless labelled "
        "as the paper's.",
        "",
    ]
    missing = [n for n in args.catalogue.split() if n not in args.runs]
    if missing:
        lines += [
            f"Runs here: {len(runs)} of the {args.preset} catalogue's {len(runs) + len(missing)}; "
            "not run: " + ", ".join(missing) + ".",
            "",
        ]
    if curve:
        plot(curve, args.plot)
    lines += (verdict(runs) + quality(runs) + relighting(runs)
              + curve_section(curve, args.plot, args.output) + settings(runs, args)
              + paper_table() + kurt_table() + time_table(runs + [r for r in curve if r not in runs]))
    if args.bench:
        lines += bench_section(args.bench)
    seen, every = set(), []
    for r in runs + curve:
        if r.name not in seen:
            seen.add(r.name)
            every.append(r)
    write_json(every, args.json)
    tmp = args.output.with_name(args.output.name + ".tmp")
    tmp.write_text("\n".join(lines).rstrip() + "\n")
    tmp.replace(args.output)


if __name__ == "__main__":
    main()
