"""python -m daa.plot draws the benchmark and ROC records with matplotlib (a test-only
dependency, pinned in scripts/bootstrap)."""

import json
import os

import pytest

import daa
import daa.plot
from conftest import DATA_DIR

RESULTS = os.path.join(DATA_DIR, "..", "bench", "results")


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_bench_plot_of_a_recorded_run(tmp_path):
    src = os.path.join(RESULTS, "2026-12-13-xeon-2core-all-backends", "results.json")
    assert daa.plot.main([src, "-o", str(tmp_path)]) == 0
    w, h = png_size(tmp_path / "2026-12-13-xeon-2core-all-backends_throughput.png")
    assert w > 800 and h > 400


def test_bench_plot_draws_only_the_kernels_measured(tmp_path):
    src = os.path.join(RESULTS, "2026-12-13-xeon-2core-all-backends", "results.json")
    with open(src) as f:
        doc = json.load(f)
    doc["records"] = [r for r in doc["records"] if r.get("kernel") == "morph"]
    out = daa.plot.plot_throughput(doc, str(tmp_path / "morph.png"))
    w, h = png_size(out)
    assert w < 800  # one panel, not a grid with empty ones
    doc["records"] = []
    with pytest.raises(ValueError, match="no timed records"):
        daa.plot.plot_throughput(doc, str(tmp_path / "none.png"))


def test_roc_plot_of_an_eval_file_and_of_evaluate(tmp_path):
    src = os.path.join(RESULTS, "detectors", "synth_cascade_sbr_1.25.json")
    assert daa.plot.main([src, "-o", str(tmp_path)]) == 0
    png_size(tmp_path / "synth_cascade_sbr_1.25_roc.png")
    # what daa.evaluate returns is the same document
    s = daa.synthesize(160, 120, seed=2, frames=4, targets=2)
    det = daa.CascadeDetector(daa.Context("reference"))
    dets = [det.process(f) for f in s.frames]
    s.write_truth(tmp_path / "truth.json")
    doc = daa.evaluate(dets, tmp_path / "truth.json")
    (tmp_path / "eval.json").write_text(json.dumps(doc))
    assert daa.plot.kind_of(json.loads((tmp_path / "eval.json").read_text())) == "eval"
    png_size(daa.plot.plot_roc([doc], str(tmp_path / "roc.png"), ["synthetic"]))


def test_unknown_document_is_refused():
    with pytest.raises(ValueError, match="not a daa"):
        daa.plot.kind_of({"something": 1})
