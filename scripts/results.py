#!/usr/bin/env python3
"""Writes docs/results.md from the files scripts/results.mk leaves in its folder.

    results.py --preset paper --dir out/results/paper [--bench bench-nmf.txt] -o docs/results.md \
        marble-T16-C1 checker4-T20-C2 ...

Each run folder holds nmf.eval.json and tsvd.eval.json (sss-eval --json rows) and the manifests
of every step (their "timing"). Every figure of the document comes from those files or from
bench_nmf's report; only Peers et al.'s Table 1 is transcribed, and labelled as theirs.
Standard library only.
"""
import argparse
import json
import math
import pathlib
import re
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
# The range of the average relative error over their samples, and their weakest compression.
PAPER_AVG_RANGE = (0.005, 0.096)
TARGET_RATIO = 1 / 35


def load(path):
    with open(path) as f:
        return json.load(f)


def timing(path):
    """Seconds of the step whose manifest is `path` (0 when it is missing)."""
    p = pathlib.Path(path)
    if not p.exists():
        return 0.0
    return float(load(p).get("timing", {}).get("seconds", 0.0))


def ratio_text(r):
    return f"1/{round(1 / r)}" if r < 1 else f"{r:.2f}"


def errors_text(e):
    return f"{e['min']:.3f} / {e['avg']:.3f} / {e['max']:.3f}"


def duration_text(s):
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


class Run:
    def __init__(self, folder, name):
        m = re.fullmatch(r"(.+)-T(\d+)-C(\d+)", name)
        if not m:
            sys.exit(f"results.py: error: run name {name!r} is not MATERIAL-T<terms>-C<clusters>")
        self.name, self.material = name, m.group(1)
        self.terms, self.clusters = int(m.group(2)), int(m.group(3))
        d = folder / name
        try:
            self.nmf = load(d / "nmf.eval.json")
            self.tsvd = load(d / "tsvd.eval.json")
            self.nmf_manifest = load(d / "nmf.h5.json")
            self.tsvd_manifest = load(d / "tsvd.h5.json")
        except (OSError, ValueError) as e:
            sys.exit(f"results.py: error: {e}; run the catalogue first (make results)")
        self.seconds = {
            "truth": timing(folder / f"truth-{self.material}.h5.json"),
            "cluster": timing(d / "clusters.h5.json"),
            "nmf": timing(d / "nmf.h5.json"),
            "tsvd": timing(d / "tsvd.h5.json"),
            "eval": timing(d / "nmf-errors.exr.json") + timing(d / "tsvd-errors.exr.json"),
        }

    @property
    def nmf_seconds_per_iteration(self):
        t = self.nmf_manifest.get("timing", {})
        if "seconds_per_iteration" not in t:
            return "-"
        return f"{t['seconds_per_iteration']:.2f} ({t.get('cpu_seconds_per_iteration', 0):.2f})"

    @property
    def rank(self):
        return self.tsvd_manifest["stats"]["rank"]

    @property
    def gain(self):
        """tsvd's average relative error over nmf's: > 1 when dividing out g wins."""
        a, b = self.nmf["relative_error"]["avg"], self.tsvd["relative_error"]["avg"]
        return b / a if a > 0 else math.inf


def settings(runs, args):
    e = runs[0].nmf
    grid = "x".join(str(v) for v in e["grid"])
    return [
        "## Settings",
        "",
        f"- Preset `{args.preset}` of the rig-sim catalogue (`examples/materials/*.json`): "
        f"{grid} points, K = {e['kernel_size']}, {e['original_bytes'] / 1e6:.1f} MB of "
        "responses per material (N K^2 3 float32), ground truth from `rig-sim truth`.",
        f"- nmf: `--terms T`, {args.iterations} iterations at most (default tolerance), "
        f"`--seed {args.seed}` for nmf and cluster; "
        "C = 1 is one kernel of every point (the mean response, Peers' marble close-up); "
        "C > 1 takes the clusters and kernels of `cluster --clusters C` (defaults).",
        "- tsvd: `tsvd --match nmf.h5`, per channel the best rank-r approximation of the "
        "N x K^2 matrix R'(xi, d) with r the largest rank whose float32 storage "
        "(3 (r (N + K^2) + r) values) is no more than the nmf model's (F, H and kernels). "
        "Entries whose exit point is outside the grid are set to 0 before the SVD.",
        "- Both are scored by `sss-eval` against the truth over the measured support (exit point "
        "inside the grid), per response `||R_i - R~_i|| / ||R_i||` over all three channels.",
        "",
    ]


def quality(runs):
    out = [
        "## Quality: nmf (g divided out) against the plain truncated SVD at equal storage",
        "",
        "Measured here. Relative error per response, min / avg / max over the points.",
        "",
        "| material | T | C | nmf ratio | nmf rel. error | nmf PSNR (dB) | tsvd rank | tsvd ratio "
        "| tsvd rel. error | tsvd PSNR (dB) | tsvd avg / nmf avg |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        psnr = lambda e: "inf" if e["psnr_db"] is None else f"{e['psnr_db']:.1f}"
        out.append(
            f"| {r.material} | {r.terms} | {r.clusters} | {r.nmf['ratio_text']} | "
            f"{errors_text(r.nmf['relative_error'])} | {psnr(r.nmf)} | {r.rank} | "
            f"{r.tsvd['ratio_text']} | {errors_text(r.tsvd['relative_error'])} | "
            f"{psnr(r.tsvd)} | {r.gain:.2f} |"
        )
    return out + [""]


def verdict(runs):
    lo, hi = PAPER_AVG_RANGE
    in_range = [r for r in runs if lo <= r.nmf["relative_error"]["avg"] <= hi]
    compact = [r for r in runs if r.nmf["ratio"] <= TARGET_RATIO * 1.0005]
    wins = [r for r in runs if r.gain > 1]
    gains = [r.gain for r in runs if math.isfinite(r.gain) and r.gain > 0]
    geo = math.exp(sum(math.log(g) for g in gains) / len(gains)) if gains else math.nan
    if len(wins) == len(runs):
        head = f"**Dividing out g wins at equal storage in all {len(runs)} runs**"
    elif not wins:
        head = f"**Dividing out g does not win at equal storage: the plain truncated SVD is better in all {len(runs)} runs**"
    else:
        head = f"**Dividing out g wins at equal storage in {len(wins)} of {len(runs)} runs**"
    best = max(runs, key=lambda r: r.gain)
    worst = min(runs, key=lambda r: r.gain)
    return [
        "## Verdict",
        "",
        f"{head} (computed from the table above): the truncated SVD's average relative error is "
        f"{geo:.2f}x nmf's (geometric mean over the runs; from {worst.gain:.2f}x for "
        f"{worst.name} to {best.gain:.2f}x for {best.name}).",
        "",
        "- At equal storage the two spend it differently: nmf's H is indexed by the exit point "
        "(T x N per channel), the truncated SVD's V by the offset within the window (r x K^2), "
        "so the SVD affords r = "
        + ", ".join(sorted({f"{r.rank} (T = {r.terms})" for r in runs}))
        + " ranks.",
        f"- nmf's average relative error lies within the paper's range ({lo} - {hi}) in "
        f"{len(in_range)} of {len(runs)} runs"
        + (
            ": outside it " + ", ".join(f"{r.name} ({r.nmf['relative_error']['avg']:.3f})" for r in runs if r not in in_range)
            if len(in_range) < len(runs)
            else ""
        )
        + ".",
        f"- Compression 1/35 or better in {len(compact)} of {len(runs)} runs"
        + (
            ": not " + ", ".join(f"{r.name} ({r.nmf['ratio_text']})" for r in runs if r not in compact)
            if len(compact) < len(runs)
            else ""
        )
        + ".",
        "",
    ]


def paper_table():
    out = [
        "## Peers et al. 2006, Table 1 (the paper's figures, for reference; not measured here)",
        "",
        "Their measured samples, as printed in the paper (the OCR of the table reads the clusters "
        "of the first four rows as \"100\"; 10 fits the text). The catalogue material that "
        "imitates each sample is named; rig-sim's are smaller (see Settings).",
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


def time_table(runs):
    out = [
        "## Time on this machine",
        "",
        "Seconds per step from the manifests' `timing` (wall clock; the machine may be shared, "
        "which the CPU seconds per nmf iteration, summed over threads, show). "
        "The truth of a material is computed once and shared by its runs.",
        "",
        "| run | truth | cluster | nmf | nmf s/iteration (CPU) | tsvd | sss-eval (both) |",
        "|---|---|---|---|---|---|---|",
    ]
    total, seen = 0.0, set()
    for r in runs:
        s = r.seconds
        truth = s["truth"] if r.material not in seen else 0.0
        seen.add(r.material)
        total += truth + s["cluster"] + s["nmf"] + s["tsvd"] + s["eval"]
        out.append(
            f"| {r.name} | {truth:.0f} | {s['cluster']:.0f} | {s['nmf']:.0f} | "
            f"{r.nmf_seconds_per_iteration} | {s['tsvd']:.0f} | "
            f"{s['eval']:.0f} |"
        )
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", required=True)
    ap.add_argument("--dir", required=True, type=pathlib.Path)
    ap.add_argument("--iterations", type=int, required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bench")
    ap.add_argument("--catalogue", default="", help="every run of the preset, space-separated")
    ap.add_argument("-o", "--output", required=True, type=pathlib.Path)
    ap.add_argument("runs", nargs="+")
    args = ap.parse_args()
    runs = [Run(args.dir, n) for n in args.runs]
    lines = [
        "# Results",
        "",
        "Generated by `make results` (scripts/results.mk, scripts/results.py) from the files it "
        f"wrote in `{args.dir}`; re-run it rather than editing this file. "
        "Figures are measured on the rig-sim ground truth unless labelled as the paper's.",
        "",
    ]
    missing = [n for n in args.catalogue.split() if n not in args.runs]
    if missing:
        lines += [
            f"Runs here: {len(runs)} of the {args.preset} catalogue's {len(runs) + len(missing)}; "
            "not run: " + ", ".join(missing) + ".",
            "",
        ]
    lines += verdict(runs) + quality(runs) + settings(runs, args) + paper_table() + time_table(runs)
    if args.bench:
        lines += bench_section(args.bench)
    tmp = args.output.with_name(args.output.name + ".tmp")
    tmp.write_text("\n".join(lines).rstrip() + "\n")
    tmp.replace(args.output)


if __name__ == "__main__":
    main()
