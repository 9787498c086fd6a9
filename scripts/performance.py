#!/usr/bin/env python3
"""Runs examples/marble-paper from nothing, then its re-runs, and writes docs/performance.md.

    scripts/performance.py [--out out/marble-paper] [-o docs/performance.md] [--bin build/bin] \
        [--jobs 2] [--var NAME=VALUE ...] [--page]

`make performance` runs it at the paper size (hours on two cores); tests/cli/performance.bats
runs it on a reduced grid through --var (MATERIAL, ROI, SPACING, KERNEL). The runs: the recipe
from nothing (OUT is emptied first), a re-run with nothing changed, one after touching
calib/homography.json, one with TERMS raised by one (OUT is left at that TERMS), then the
extraction alone at MEMORY_MB=1024 and then on one core (EXTRACT_THREADS=1), each checked
byte-identical to the default's. Each is timed
with the machine's load before and after, and the tools it ran are read from make's output and
checked against what should run. The per-stage table comes from the manifests the first run
left (each tool's `timing.process_seconds`, `cpu_seconds`, `peak_rss_mb`, the load when it
started and ended; its outputs, whose sizes are the bytes written) and the raw brackets'
exposure times. Standard library and h5py (python3-h5py).
"""
import argparse
import collections
import hashlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time

# The order of the chain, for the table; a tool not listed goes last.
ORDER = ["rig-sim truth", "proj-pattern", "cam-bracket", "black-level", "hdr-merge", "demosaic",
         "homography-fit", "psf-fit", "rig-sim camera", "extract-responses", "rig-sim responses-error",
         "cluster", "nmf", "knmf", "svd-ga", "tsvd", "sss-eval", "relight", "export-textures",
         "sss-report"]
# Per-pattern stages: their per-run figure is per pattern (bracket).
PER_PATTERN = {"cam-bracket", "hdr-merge", "demosaic"}
# The comparison steps and the simulator: not part of what a lab runs.
SIMULATION = {"rig-sim truth", "rig-sim camera", "rig-sim responses-error", "cam-bracket"}


def manifests(out):
    """Every tool manifest under `out`: (path, document)."""
    for root, _, files in os.walk(out):
        for name in sorted(files):
            if not name.endswith(".json"):
                continue
            path = os.path.join(root, name)
            try:
                with open(path) as f:
                    doc = json.load(f)
            except (OSError, ValueError):
                continue
            if isinstance(doc, dict) and "tool" in doc and isinstance(doc.get("timing"), dict):
                yield path, doc


def stages(out):
    """Per tool: runs, wall and CPU seconds, peak memory, bytes written, loads."""
    acc = collections.OrderedDict()
    for path, doc in manifests(out):
        t = doc["timing"]
        s = acc.setdefault(doc["tool"], {"runs": 0, "wall": 0.0, "cpu": 0.0, "walls": [], "rss": 0.0,
                                         "bytes": 0, "loads": [], "measured": 0})
        s["runs"] += 1
        if "process_seconds" in t:
            s["measured"] += 1
            s["wall"] += t["process_seconds"]
            s["walls"].append(t["process_seconds"])
            s["cpu"] += t.get("cpu_seconds", 0.0)
            s["rss"] = max(s["rss"], t.get("peak_rss_mb", 0.0))
        s["loads"] += [t[k] for k in ("load_average_start", "load_average_end") if k in t]
        # An iterative fit's iterations and whether its tolerance stopped it (nmf, knmf).
        fit = doc.get("stats", {})
        if isinstance(fit, dict) and "iterations" in fit and "converged" in fit and "iterations" not in s:
            s["iterations"], s["converged"] = fit["iterations"], bool(fit["converged"])
        for o in doc.get("outputs", []):
            p = o.get("path", "")
            if not os.path.isabs(p):
                p = os.path.join(os.path.dirname(path), p)
            if os.path.isfile(p):
                s["bytes"] += os.path.getsize(p)
        # The manifest itself is written too.
        s["bytes"] += os.path.getsize(path)
    return acc


def bracket_seconds(out, readout_s):
    """Per grid bracket, what its capture takes on the rig: the exposures plus a readout each."""
    try:
        import h5py
    except ImportError:
        return []
    raw = os.path.join(out, "raw")
    times = []
    for name in sorted(os.listdir(raw)) if os.path.isdir(raw) else []:
        if name.startswith("grid-") and name.endswith(".h5"):
            with h5py.File(os.path.join(raw, name), "r") as f:
                e = list(f["exposure_s"][()])
            times.append(sum(e) + readout_s * len(e))
    return times


def fmt(v, digits=1):
    if v >= 100:
        return f"{v:.0f}"
    return f"{v:.{digits}f}"


def load_range(loads):
    if not loads:
        return "?"
    lo, hi = min(loads), max(loads)
    return f"{lo:.1f}" if abs(hi - lo) < 0.05 else f"{lo:.1f}-{hi:.1f}"


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RECIPE = os.path.join(ROOT, "examples", "marble-paper", "Makefile")
SUBCOMMANDS = ("truth", "camera", "responses-error")
# What each re-run must and must not run (tool names as the table writes them).
ACQUISITION = ("cam-bracket", "black-level", "hdr-merge", "demosaic", "homography-fit")


def tools_run(log, bin_dir):
    """The tools make ran, in order of first appearance, with counts, from its echoed commands."""
    counts = collections.OrderedDict()
    pat = re.compile(re.escape(bin_dir.rstrip("/")) + r"/([a-z][a-z0-9-]*)(?: (" + "|".join(SUBCOMMANDS) + r")\b)?")
    for line in log.splitlines():
        m = pat.search(line)
        if m:
            name = m.group(1) + (" " + m.group(2) if m.group(2) else "")
            counts[name] = counts.get(name, 0) + 1
    return list(counts.items())


def run_make(label, out, bin_dir, jobs, variables, log_dir):
    cmd = ["make", "--no-print-directory", "-f", RECIPE, f"OUT={out}", f"BIN={bin_dir}", f"-j{jobs}"]
    cmd += variables
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    before = os.getloadavg()[0]
    t0 = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    seconds = time.monotonic() - t0
    after = os.getloadavg()[0]
    safe = re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")
    with open(os.path.join(log_dir, f"performance-{safe}.log"), "w") as f:
        f.write(p.stdout)
    if p.returncode != 0:
        sys.stderr.write(p.stdout[-4000:])
        raise SystemExit(f"performance.py: error: the run '{label}' failed (make exit {p.returncode}); "
                         f"see {log_dir}/performance-{safe}.log")
    print(f"performance.py: {label}: {seconds:.1f} s", file=sys.stderr)
    return {"label": label, "seconds": seconds, "load_before": before, "load_after": after,
            "tools": tools_run(p.stdout, bin_dir)}


def check(run, must, must_not):
    names = [t for t, _ in run["tools"]]
    missing = [t for t in must if t not in names]
    extra = [t for t in must_not if t in names]
    run["expected"] = not missing and not extra
    run["why"] = "; ".join(([f"did not run {', '.join(missing)}"] if missing else [])
                           + ([f"ran {', '.join(extra)}"] if extra else []))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "marble-paper"), help="the run's folder (emptied)")
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "docs", "performance.md"), help="the Markdown to write")
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"), help="the tools")
    ap.add_argument("--jobs", type=int, default=2, help="make -j")
    ap.add_argument("--var", action="append", default=[], metavar="NAME=VALUE",
                    help="a make variable for every run (e.g. a reduced ROI)")
    ap.add_argument("--terms", type=int, default=16, help="the recipe's TERMS (the re-run uses one more)")
    ap.add_argument("--memory-mb", type=int, default=1024,
                    help="MEMORY_MB of the extraction run again last (its peak memory; checked byte-identical)")
    ap.add_argument("--page", action="store_true",
                    help="run nothing: write the page again from OUT's performance-runs.json")
    a = ap.parse_args()
    if a.page:
        saved = os.path.join(os.path.abspath(a.out), "performance-runs.json")
        try:
            with open(saved) as f:
                doc = json.load(f)
        except (OSError, ValueError) as e:
            ap.error(f"--page: cannot read {saved} ({e}); run performance.py without --page first")
        write(os.path.abspath(a.out), doc["record"], doc["stages"], a.output)
        return 0
    for v in a.var:
        if "=" not in v:
            ap.error(f"--var: expected NAME=VALUE, got {v!r}")
    out, bin_dir = os.path.abspath(a.out), os.path.abspath(a.bin)
    if not os.path.isfile(os.path.join(bin_dir, "extract-responses")):
        ap.error(f"--bin {bin_dir} holds no extract-responses; build first (make build)")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    variables = a.var + [f"TERMS={a.terms}"]
    record = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cores": os.cpu_count(),
              "jobs": a.jobs, "args": " ".join(f"--var {v}" for v in a.var), "runs": []}
    # Every run after the first, by the label the page and the Incomplete line name it by.
    record["planned"] = planned = ["nothing changed", "calib/homography.json touched",
                                   f"TERMS {a.terms} -> {a.terms + 1}", f"MEMORY_MB={a.memory_mb}", "one core"]

    def save(st):
        """The record so far, and the page from it: an hours-long run shows what it has measured."""
        with open(os.path.join(out, "performance-runs.json"), "w") as f:
            json.dump({"record": record, "stages": st}, f, indent=1)
        write(out, record, st, a.output)

    first = run_make("from nothing", out, bin_dir, a.jobs, variables, out)
    record["runs"].append(first)
    st = stages(out)
    save(st)
    again = run_make(planned[0], out, bin_dir, a.jobs, variables, out)
    check(again, [], [t for t, _ in first["tools"]])
    record["runs"].append(again)
    save(st)
    os.utime(os.path.join(out, "calib", "homography.json"))
    recal = run_make(planned[1], out, bin_dir, a.jobs, variables, out)
    check(recal, ["extract-responses", "nmf"], ACQUISITION)
    record["runs"].append(recal)
    save(st)
    terms = run_make(planned[2], out, bin_dir, a.jobs,
                     a.var + [f"TERMS={a.terms + 1}"], out)
    check(terms, ["nmf"], ACQUISITION + ("psf-fit", "extract-responses", "cluster"))
    record["runs"].append(terms)
    save(st)
    default = sha256(os.path.join(out, "responses.h5"))
    record["streamed"] = extraction_again(planned[3], out, bin_dir, a.jobs,
                                          a.var + [f"TERMS={a.terms + 1}", f"MEMORY_MB={a.memory_mb}"], default)
    record["streamed"]["memory_mb"] = a.memory_mb
    save(st)
    # Back at the default budget, so the extraction's parameters change again and it runs.
    record["one_core"] = extraction_again(planned[4], out, bin_dir, a.jobs,
                                          a.var + [f"TERMS={a.terms + 1}", "EXTRACT_THREADS=1"], default)
    save(st)
    bad = [r for r in record["runs"][1:] if not r["expected"]]
    for r in bad:
        print(f"performance.py: error: the re-run '{r['label']}' {r['why']}", file=sys.stderr)
    for key in ("streamed", "one_core"):
        if not record[key]["identical"]:
            bad.append(key)
            print(f"performance.py: error: responses.h5 of the run '{record[key]['label']}' differs from "
                  "the default's; the extraction must give the same bytes whatever its budget and threads",
                  file=sys.stderr)
    return 1 if bad else 0


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def extraction_again(label, out, bin_dir, jobs, variables, default_sha):
    """Extraction alone again with `variables` (one of them a changed extraction parameter, so that
    make runs it): its time and peak memory, and whether its responses.h5 is byte-identical to
    the default run's (`default_sha`). It leaves OUT's extraction at those variables."""
    responses = os.path.join(out, "responses.h5")
    run = run_make(label, out, bin_dir, jobs, variables + [responses], out)
    with open(responses + ".json") as f:
        timing = json.load(f).get("timing", {})
    return {"label": label, "seconds": run["seconds"], "tools": run["tools"],
            "identical": sha256(responses) == default_sha,
            "process_seconds": timing.get("process_seconds", 0.0), "cpu_seconds": timing.get("cpu_seconds", 0.0),
            "peak_rss_mb": timing.get("peak_rss_mb", 0.0),
            "loads": [timing[k] for k in ("load_average_start", "load_average_end") if k in timing]}


def factor_times(out, st):
    """nmf's and knmf's time in the run from nothing against what docs/results.md states for the
    same recipe (its marble-T16-C1 row: the paper preset, 16 terms, one cluster)."""
    try:
        with open(os.path.join(ROOT, "docs", "results.json")) as f:
            rows = {r["method"]: r for r in json.load(f) if r.get("run") == "marble-T16-C1"}
    except (OSError, ValueError):
        rows = {}
    lines = []
    for method in ("nmf", "knmf"):
        s = st.get(method)
        if not s or not s["walls"]:
            continue
        try:
            with open(os.path.join(out, "params", f"{method}.json")) as f:
                p = json.load(f)
        except (OSError, ValueError):
            p = {}
        if "iterations" in s:
            fit = (f"{s['iterations']} iterations of at most {p.get('iterations', '?')}, "
                   + (f"stopped by the tolerance ({p.get('tolerance', '?')} of the error per iteration)"
                      if s["converged"] else "stopped by the budget, not the tolerance"))
        else:
            fit = f"at most {p.get('iterations', '?')} iterations"
        ref = rows.get(method)
        stated = (f"docs/results.md states {ref['seconds']:.0f} s for its marble-T16-C1 row (the same preset, "
                  f"terms and clusters, fitted to the ground truth at `make results`' budgets on a loaded "
                  f"machine): {'within' if s['walls'][0] <= ref['seconds'] else 'over'} it"
                  if ref and "seconds" in ref else "docs/results.md states no time for it")
        lines.append(f"- {method} ({fit}): **{fmt(s['walls'][0])} s** wall in the run from nothing "
                     f"(load {load_range(s['loads'])}); {stated}.")
    return lines


def write(out, runs, st, output):
    with open(os.path.join(out, "responses.h5.json")) as f:
        resp = json.load(f)
    with open(os.path.join(out, "raw", sorted(n for n in os.listdir(os.path.join(out, "raw"))
                                               if n.endswith(".h5.json"))[0])) as f:
        raw = json.load(f)
    rig_path = next((i["path"] for i in raw.get("inputs", []) if i["path"].endswith(".json")
                     and "rigs" in i["path"]), None)
    rig = {}
    if rig_path and os.path.isfile(rig_path):
        with open(rig_path) as f:
            rig = json.load(f)
    readout = rig.get("camera", {}).get("readout_s", 0.0)
    brackets = bracket_seconds(out, readout)
    grid = resp.get("grid", [0, 0])
    points = grid[0] * grid[1]
    k = resp.get("kernel_size", 0)
    patterns = sum(1 for _ in os.listdir(os.path.join(out, "raw"))
                   if _.startswith("grid-") and _.endswith(".h5"))
    first = runs["runs"][0]
    lines = [
        "# Performance: the paper-size chain on this machine",
        "",
        f"Generated by `scripts/performance.py{' ' + runs['args'] if runs.get('args') else ''}` "
        f"({runs.get('date', '?')}, {runs.get('cores', '?')} cores, `make -j{runs.get('jobs', '?')}`); "
        "do not edit by hand. The recipe is examples/marble-paper: the marble at "
        f"{grid[0]} x {grid[1]} points, K = {k} ({fmt(resp.get('stats', {}).get('bytes', 0) / 2**20)} MB "
        f"of responses), {patterns} grid patterns, on the rig {os.path.basename(rig_path or '?')}. Every figure is read from "
        "the files the run left (each tool's manifest records its wall and CPU seconds, peak memory and "
        "the machine's 1-minute load average when it started and ended), so each is quoted with the "
        "load it was measured under: on two cores a load above 2 means the step shared them.",
        "",
    ]
    done = {r["label"] for r in runs["runs"]} | {runs[k]["label"] for k in ("streamed", "one_core") if k in runs}
    pending = [p for p in runs.get("planned", []) if p not in done]
    if pending:
        lines += [f"**Incomplete: the run is still going or was stopped; not measured yet: "
                  f"{', '.join(pending)}.**", ""]
    lines += [
        "## Captures to report",
        "",
        f"The whole recipe from nothing: **{fmt(first['seconds'] / 60)} minutes** wall "
        f"(load {load_range([first['load_before'], first['load_after']])} before / after).",
        "",
        "| stage | runs | wall s | CPU s | wall s per run | peak MB | written MB | load |",
        "|---|---|---|---|---|---|---|---|",
    ]
    names = sorted(st, key=lambda n: (ORDER.index(n) if n in ORDER else len(ORDER), n))
    tot_wall = tot_cpu = 0.0
    for n in names:
        s = st[n]
        per = statistics.mean(s["walls"]) if s["walls"] else 0.0
        label = n + (" (per pattern)" if n in PER_PATTERN else "") + (" *" if n in SIMULATION else "")
        lines.append(f"| {label} | {s['runs']} | {fmt(s['wall'])} | {fmt(s['cpu'])} | {fmt(per, 2)} | "
                     f"{fmt(s['rss'], 0)} | {fmt(s['bytes'] / 2**20)} | {load_range(s['loads'])} |")
        tot_wall += s["wall"]
        tot_cpu += s["cpu"]
    lines += [
        f"| all steps | {sum(s['runs'] for s in st.values())} | {fmt(tot_wall)} | {fmt(tot_cpu)} | | "
        f"{fmt(max(s['rss'] for s in st.values()), 0)} | "
        f"{fmt(sum(s['bytes'] for s in st.values()) / 2**20)} | |",
        "",
        "`*`: the virtual rig (the device and the simulator's truth) and the comparison steps, "
        "which a lab does not run; cam-bracket's time is the simulation's, not a camera's. `wall s` "
        "sums each run's wall time, so with `-j2` it exceeds the recipe's. `peak MB` is the largest "
        "of the runs' peak resident memory; `written MB` the outputs and manifests.",
        "",
    ]
    # Extraction per point; front end per bracket against the bracket's capture.
    ex = st.get("extract-responses")
    if ex and ex["walls"] and points:
        ms = 1e3 * ex["walls"][0] / points
        inv = resp.get("stats", {}).get("inversion", {})
        lines += [
            "## Targets",
            "",
            f"- extract-responses: **{ms:.2f} ms per point** wall ({1e3 * ex['cpu'] / points:.2f} ms CPU, "
            f"{runs.get('cores', '?')} threads; the inversion's solver `{inv.get('solver', '?')}`, its "
            f"Cholesky factors {inv.get('factor_nonzeros', 0) / 1e6:.1f} M non-zeros built in "
            f"{inv.get('factor_seconds', 0):.1f} s; load {load_range(ex['loads'])}). Target: 5 ms at K = 39.",
        ]
        one = runs.get("one_core")
        if one:
            ms1 = 1e3 * one["process_seconds"] / points
            lines.append(
                f"- extract-responses on one core (`EXTRACT_THREADS=1`, alone again): **{ms1:.2f} ms per point** "
                f"({fmt(one['process_seconds'])} s, {1e3 * one['cpu_seconds'] / points:.2f} ms CPU; load "
                f"{load_range(one['loads'])}), its responses.h5 "
                f"{'byte-identical to' if one['identical'] else 'DIFFERENT from'} the two threads'. "
                f"Target: 5 ms per point on one core: {'met' if ms1 <= 5 else 'missed'}.")
    hm, dm = st.get("hdr-merge"), st.get("demosaic")
    if hm and dm and brackets:
        # hdr-merge and demosaic also process the calibration's captures; per bracket means.
        front = statistics.mean(hm["walls"]) + statistics.mean(dm["walls"])
        front_cpu = (hm["cpu"] / max(1, hm["measured"])) + (dm["cpu"] / max(1, dm["measured"]))
        cap = statistics.mean(brackets)
        lines += [
            f"- Front end per bracket (hdr-merge + demosaic, means over their runs): **{front:.2f} s** wall, "
            f"{front_cpu:.2f} s CPU, against **{cap:.2f} s** for the bracket's capture on the rig (its "
            f"{len(brackets)} grid brackets' exposures plus a {readout * 1e3:.0f} ms readout per frame, "
            f"no settling): {'faster' if front < cap else 'slower'} by {max(front, cap) / min(front, cap):.1f}x, "
            f"so `make -j` {'keeps up with' if front < cap else 'falls behind'} a live rig on one core.",
        ]
    peak = max((s["rss"] for s in st.values()), default=0.0)
    lines += [
        f"- Peak memory of any step: **{peak:.0f} MB** "
        f"({max(st, key=lambda n: st[n]['rss'])}). Target: 4096 MB with the default options.",
    ]
    sm = runs.get("streamed")
    if sm:
        mb = sm["memory_mb"]
        over = [n for n in names if st[n]["rss"] > mb and n != "extract-responses"]
        ran = ", ".join(t for t, _ in sm["tools"]) or "none"
        if over:
            rest = (f"Steps above {mb} MB with their defaults: "
                    + ", ".join(f"{n}{' *' if n in SIMULATION else ''} ({st[n]['rss']:.0f} MB)" for n in over) + ".")
        elif sm["peak_rss_mb"] <= mb:
            rest = f"No other step exceeds {mb} MB with its defaults: the whole chain runs within {mb} MB."
        else:
            rest = f"No other step exceeds {mb} MB with its defaults; the extraction at that budget does."
        lines += [
            f"- Within {mb} MB: extraction again with `MEMORY_MB={mb}` (ran: {ran}; {fmt(sm['seconds'])} s wall, "
            f"load {load_range(sm['loads'])}) peaks at **{sm['peak_rss_mb']:.0f} MB**, its responses.h5 "
            f"{'byte-identical to' if sm['identical'] else 'DIFFERENT from'} the default's. {rest} "
            f"Target: 1024 MB at a stated budget.",
        ]
    lines += factor_times(out, st)
    lines += [
        "",
        "## Re-runs",
        "",
        "| change | wall s | load before / after | steps run |",
        "|---|---|---|---|",
    ]
    for r in runs["runs"][1:]:
        ran = ", ".join(f"{t} x{c}" if c > 1 else t for t, c in r["tools"]) or "none"
        lines.append(f"| {r['label']} | {fmt(r['seconds'])} | "
                     f"{r['load_before']:.1f} / {r['load_after']:.1f} | {ran} |")
    lines += [
        "",
        "Each re-run is checked against what should run: with nothing changed, no tool; after "
        "touching calib/homography.json (a recalibration that happens to give the same mapping), "
        "the blur fit (psf-fit reads the mapping), extraction and everything that reads the "
        "responses, but none of the captures, merges, demosaics or the homography fit; with a new "
        "TERMS, nmf and what depends on it, not the acquisition, extraction or clustering. "
        + ("Not all of them have run yet." if len(runs["runs"]) < 4 else
           "All three did as they should." if all(r.get("expected") for r in runs["runs"][1:]) else
           "Not as they should: " + "; ".join(f"{r['label']}: {r['why']}" for r in runs["runs"][1:]
                                              if not r.get("expected")) + "."),
        "",
    ]
    text = "\n".join(lines)
    tmp = output + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, output)


if __name__ == "__main__":
    sys.exit(main())
