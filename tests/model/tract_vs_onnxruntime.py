"""The shipped collapse model in two runtimes: Cairn (tract) and onnxruntime must agree.

    python tests/model/tract_vs_onnxruntime.py CAIRN WORKDIR

Writes a small dataset with `cairn dataset`, has `cairn eval-model --save-maps` write tract's
raw output for every sample, and runs onnxruntime on the same model with the inputs prepared by
the training code's own loader (training/collapse_data.py). So it checks both the runtimes and
that Cairn prepares depth and masks exactly as training did: every map must agree within 1e-4.
Cairn runs the network cut in two (the depth-only part once per scene); the two parts, as
`cairn bench predict --export-split` writes them, must also give onnxruntime the whole model's
maps, so the cut is checked by a runtime that did not make it.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import onnxruntime as ort

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "training"))

from collapse_data import load_split, normalise_depth, read_index  # noqa: E402

TOLERANCE = 1e-4


def main() -> None:
    cairn, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    with open(os.path.join(ROOT, "assets", "collapse-model.json")) as f:
        card = json.load(f)
    size = card["input"]["size"]
    data = os.path.join(work, "data")
    subprocess.run([cairn, "dataset", "--out", data, "--count", "40", "--seed", "77",
                    "--size", str(size)], check=True)
    session = ort.InferenceSession(os.path.join(ROOT, "assets", card["model"]),
                                   providers=["CPUExecutionProvider"])
    parts = os.path.join(work, "parts")
    subprocess.run([cairn, "bench", "predict", "--runs", "1", "--export-split", parts],
                   check=True, capture_output=True)
    scene_part = ort.InferenceSession(os.path.join(parts, "scene.onnx"),
                                      providers=["CPUExecutionProvider"])
    target_part = ort.InferenceSession(os.path.join(parts, "target.onnx"),
                                       providers=["CPUExecutionProvider"])
    links = [i.name for i in target_part.get_inputs()[1:]]
    worst = 0.0
    worst_cut = 0.0
    compared = 0
    splits = sorted({s["split"] for s in read_index(data)})
    for split in splits:
        maps = os.path.join(work, f"maps-{split}")
        out = subprocess.run([cairn, "eval-model", data, "--split", split, "--save-maps", maps,
                              "--json"], check=True, capture_output=True, text=True)
        report = json.loads(out.stdout)
        samples = [s for s in read_index(data) if s["split"] == split]
        arrays = load_split(data, split, cache=False)
        depth = normalise_depth(arrays.depth)
        assert report["samples"] == len(samples), (report, len(samples))
        for i, s in enumerate(samples):
            d = depth[arrays.scene_of[i]][None, None]
            t = arrays.target[i].astype(np.float32)[None, None]
            (ours,) = session.run(None, {"depth": d, "target": t})
            features = scene_part.run(None, {"depth": d})
            (cut,) = target_part.run(None, {"target": t, **dict(zip(links, features))})
            worst_cut = max(worst_cut, float(np.abs(ours - cut).max()))
            theirs = np.load(os.path.join(maps, f"{s['scene']:06}-{s['target']:02}.npy"))
            assert theirs.shape == (size, size) and theirs.dtype == np.float32, theirs.shape
            diff = float(np.abs(ours[0, 0] - theirs).max())
            worst = max(worst, diff)
            compared += 1
            assert diff <= TOLERANCE, f"{s['target_mask']}: tract and onnxruntime differ by {diff}"
    assert compared >= 30, compared
    assert worst_cut <= TOLERANCE, f"the network cut in two differs by {worst_cut}"
    print(f"{compared} heatmaps: tract and onnxruntime {ort.__version__} agree within {worst:.2e}"
          f" (tolerance {TOLERANCE}); onnxruntime on the two parts within {worst_cut:.2e}")


if __name__ == "__main__":
    main()
