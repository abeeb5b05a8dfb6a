"""Plots of the JSON records `daa bench` and `daa eval --json` write (and daa.evaluate
returns), drawn with matplotlib (an optional dependency: pip install 'daa[plot]').

    python -m daa.plot bench/results/<run>/results.json      # -> <run>/throughput_mpl.png
    python -m daa.plot eval.json [more.json ...] -o plots/    # -> plots/eval_roc.png ...

A benchmark file gets one panel per kernel it measured (none for kernels not run): throughput
against frame size where a backend was measured at several sizes, else one bar per backend at
the size measured, with the memory-bandwidth floor where the record has one. An evaluation
file gets the ROC of each cascade stage (TP rate against false positives per frame) and the
operating point each stage ran at.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Dict, List, Optional, Sequence

KERNEL_TITLES = {
    "morph": "K1 morph",
    "select": "K2 select",
    "fit": "K3 fit",
    "flow": "K4 flow",
    "pipeline": "pipeline K1->K2->K3",
}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # an optional dependency: say how to get it
        raise SystemExit("daa.plot needs matplotlib: pip install 'daa[plot]' (or matplotlib)") from e
    return plt


def kind_of(doc: Dict[str, Any]) -> str:
    """'bench' for a `daa bench` results.json, 'eval' for `daa eval --json` / daa.evaluate()."""
    if "records" in doc:
        return "bench"
    if "roc" in doc and "as_run" in doc:
        return "eval"
    raise ValueError("not a daa bench results.json nor a daa eval JSON (no 'records', no 'roc')")


def _series_name(r: Dict[str, Any]) -> str:
    return r["backend"] + (" (peer)" if r.get("peer") else "")


def _panel_records(records: List[Dict[str, Any]], kernel: str, type_: str) -> List[Dict[str, Any]]:
    """The records of one panel: one pixel type and one setting per kernel, as the C++ plot
    chooses them (K4 jacobi at its smallest iteration count, K3 without refinement)."""
    sel = [r for r in records if r.get("kernel") == kernel and r.get("type") == type_ and
           isinstance(r.get("throughput"), (int, float))]
    if kernel == "flow":
        jac = [r for r in sel if r["params"].get("variant") == "jacobi"] or sel
        n = min(r["params"].get("iterations", 0) for r in jac) if jac else 0
        sel = [r for r in jac if r["params"].get("iterations", 0) == n]
    if kernel == "fit":
        sel = [r for r in sel if r.get("peer") or r["params"].get("refine", 0) == 0]
    return sel


def _panel_title(kernel: str, type_: str, recs: List[Dict[str, Any]]) -> str:
    title = f"{KERNEL_TITLES.get(kernel, kernel)} {type_}"
    if kernel == "flow" and recs:
        p = recs[0]["params"]
        title += f" {p.get('variant', '')} N={p.get('iterations', '-')}"
    if kernel == "fit":
        title += " (refine 0)"
    return title


def plot_throughput(doc: Dict[str, Any], path: str, type_: Optional[str] = None) -> str:
    """Draws a `daa bench` results.json document; returns the path written."""
    plt = _pyplot()
    records = [r for r in doc["records"] if r.get("status") == "ok"]
    types = [r["type"] for r in records if isinstance(r.get("type"), str)]
    if type_ is None:
        type_ = "u8" if "u8" in types else (types[0] if types else "u8")
    kernels = [k for k in KERNEL_TITLES if _panel_records(records, k, type_)]
    kernels += sorted({r["kernel"] for r in records if r.get("kernel") not in KERNEL_TITLES and
                       _panel_records(records, r["kernel"], type_)})
    if not kernels:
        raise ValueError(f"no timed records of type {type_} in the document")
    bw = (doc.get("bandwidth") or {}).get("floor_gbps", 0.0) or 0.0
    cols = min(3, len(kernels))
    rows = math.ceil(len(kernels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.2 * rows), squeeze=False, layout="constrained")
    names = sorted({_series_name(r) for r in records})
    colours = {n: plt.get_cmap("tab10")(i % 10) for i, n in enumerate(names)}
    for ax, kernel in zip(axes.flat, kernels):
        recs = _panel_records(records, kernel, type_)
        unit = recs[0].get("throughput_unit", "")
        series: Dict[str, List] = {}
        for r in recs:
            series.setdefault(_series_name(r), []).append((r["megapixels"], r["throughput"]))
        floor = sorted({(r["megapixels"], bw * 1e9 * r["work"] / r["floor_bytes"]) for r in recs
                        if not r.get("peer") and bw > 0 and (r.get("floor_bytes") or 0) > 0 and r.get("work")})
        several_sizes = any(len({p[0] for p in pts}) > 1 for pts in series.values())
        if several_sizes:
            for name, pts in sorted(series.items()):
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="s" if "(peer)" in name else "o",
                        linestyle=":" if "(peer)" in name else "-", color=colours[name], label=name)
            if floor:
                ax.plot([f[0] for f in floor], [f[1] for f in floor], color="black", linewidth=2.5,
                        label="floor (bandwidth)")
            ax.set_xlabel("megapixels")
        else:
            order = sorted(series.items(), key=lambda kv: -max(p[1] for p in kv[1]))
            labels = [n for n, _ in order]
            values = [max(p[1] for p in pts) for _, pts in order]
            ax.barh(labels, values, color=[colours[n] for n in labels], hatch=None)
            ax.invert_yaxis()
            ax.set_xscale("log")
            if floor:
                ax.axvline(floor[-1][1], color="black", linestyle="--", linewidth=1.5, label="floor (bandwidth)")
                ax.legend(loc="lower right", fontsize="small")
            mp = recs[0]["megapixels"]
            ax.set_xlabel(f"{unit} at {mp:.3g} MP (log)")
            ax.grid(axis="x", which="both", alpha=0.3)
        ax.set_title(_panel_title(kernel, type_, recs))
        if several_sizes:
            ax.set_yscale("log")
            ax.set_ylabel(unit)
            ax.grid(which="both", alpha=0.3)
            ax.legend(fontsize="small")
    for ax in list(axes.flat)[len(kernels):]:
        ax.set_visible(False)
    m = doc.get("machine") or {}
    fig.suptitle(f"daa bench: throughput ({m.get('cpu_model', '')}, {m.get('date_utc', '')})")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


STAGE_NAMES = ["stage 1 (K2 response)", "stage 2 (SVM LLR)", "stage 3 (track length)"]


def plot_roc(docs: Sequence[Dict[str, Any]], path: str, titles: Optional[Sequence[str]] = None) -> str:
    """Draws the ROC of each stage of one or more `daa eval` documents on one axes."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    styles = ["-", "--", ":", "-."]
    for i, doc in enumerate(docs):
        label = (titles[i] if titles else "") or ""
        for k, pts in enumerate(doc["roc"]):
            if not pts:
                continue
            pts = sorted(pts, key=lambda p: (p[2], p[1]))  # a staircase: FP, then TP ascending
            fp = [max(p[2], 1e-3) for p in pts]
            ax.plot(fp, [p[1] for p in pts], color=plt.get_cmap("tab10")(k), linestyle=styles[i % 4],
                    label=(label + ": " if label else "") + STAGE_NAMES[k])
        for k, a in enumerate(doc["as_run"]):
            if a.get("tp", 0) > 0 or a.get("fp_per_frame", 0) > 0:
                ax.plot(max(a["fp_per_frame"], 1e-3), a["tp"], marker="o", color=plt.get_cmap("tab10")(k),
                        markeredgecolor="black")
    ax.set_xscale("log")
    ax.set_xlabel("false positives per frame (log; 0 drawn at 1e-3)")
    ax.set_ylabel("true positive rate")
    ax.set_ylim(0, 1.02)
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="lower right")
    frames = ", ".join(f"{d.get('frames', '?')} frames / {d.get('truth', '?')} truth" for d in docs)
    ax.set_title(f"ROC per stage ({frames}); dots: as run")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m daa.plot", description=__doc__.split("\n\n")[0])
    ap.add_argument("json", nargs="+", help="results.json of daa bench, or daa eval --json files")
    ap.add_argument("-o", "--out", help="output folder (default: next to each input)")
    ap.add_argument("--type", help="pixel type of the benchmark panels (default: u8 when measured)")
    args = ap.parse_args(argv)
    written = []
    for p in args.json:
        with open(p) as f:
            doc = json.load(f)
        out_dir = args.out or os.path.dirname(os.path.abspath(p))
        os.makedirs(out_dir, exist_ok=True)
        stem = os.path.splitext(os.path.basename(p))[0]
        if stem == "results":  # bench/results/<run>/results.json: name it after the run
            stem = os.path.basename(os.path.dirname(os.path.abspath(p))) or stem
        if kind_of(doc) == "bench":
            written.append(plot_throughput(doc, os.path.join(out_dir, stem + "_throughput.png"), args.type))
        else:
            written.append(plot_roc([doc], os.path.join(out_dir, stem + "_roc.png"), [stem]))
    for w in written:
        print(w)
    return 0


if __name__ == "__main__":
    sys.exit(main())
