"""Exports the best checkpoint of a run to ONNX and writes its card beside it.

    python training/export.py --data DATA --work RUN --out assets/collapse-model.onnx

The card (same name, .json) records what Cairn's predictor reads (input size and depth
normalisation) and what a reader of the model wants to know: the dataset, the training run, the
validation and test metrics, and how to make the model again. The test metrics are computed
here by onnxruntime on the exported file itself, not by PyTorch on the checkpoint.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

import numpy as np
import onnxruntime as ort
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from collapse_data import (  # noqa: E402
    FAR_MM,
    NEAR_MM,
    load_split,
    normalise_depth,
    per_object_mean,
    read_manifest,
)
from collapse_model import CollapseNet, Exported, parameters  # noqa: E402

OPSET = 17


@torch.no_grad()
def choose_threshold(net: CollapseNet, root: str) -> dict:
    """The raw probability threshold with the best IoU on the validation split, from histograms
    of the probabilities of collapsing and standing pixels (the target's own pixels left out),
    after the per-object step the predictor applies."""
    val = load_split(root, "val")
    depth = normalise_depth(val.depth)
    bins = 200
    pos = np.zeros(bins, dtype=np.int64)
    neg = np.zeros(bins, dtype=np.int64)
    for start in range(0, len(val), 64):
        idx = np.arange(start, min(start + 64, len(val)))
        d = torch.from_numpy(depth[val.scene_of[idx]]).unsqueeze(1)
        t = torch.from_numpy(val.target[idx].astype(np.float32)).unsqueeze(1)
        prob = torch.sigmoid(net(d, t)).numpy()[:, 0]
        prob = np.stack([per_object_mean(p, val.instances[val.scene_of[i]], val.target_id[i])
                         for p, i in zip(prob, idx)])
        keep = val.target[idx] == 0
        b = np.minimum((prob * bins).astype(np.int64), bins - 1)
        y = val.label[idx] == 1
        pos += np.bincount(b[keep & y], minlength=bins)
        neg += np.bincount(b[keep & ~y], minlength=bins)
    # Predicted positive: bins at or above k.
    tp = np.cumsum(pos[::-1])[::-1]
    fp = np.cumsum(neg[::-1])[::-1]
    fn = pos.sum() - tp
    iou = tp / np.maximum(tp + fp + fn, 1)
    # Bin 0 would say every pixel collapses, and has no logit to shift by.
    k = 1 + int(np.argmax(iou[1:]))
    total = pos.sum() + neg.sum() + int((val.target == 1).sum())
    return {"raw_threshold": k / bins, "validation_iou": float(iou[k]),
            "validation_iou_at_0.5": float(iou[bins // 2]),
            "validation_pixel_accuracy": float(1 - (fp[k] + fn[k]) / total)}


def split_metrics(session: ort.InferenceSession, root: str, split: str, threshold: float) -> dict:
    """Pixel accuracy, IoU, precision and recall of the exported model on one split, scored as
    Cairn's predictor answers (one probability per object)."""
    test = load_split(root, split)
    depth = normalise_depth(test.depth)
    tp = fp = fn = tn = 0
    by_arrangement: dict[str, list[int]] = {}
    for i in range(len(test)):
        d = depth[test.scene_of[i]][None, None]
        t = test.target[i].astype(np.float32)[None, None]
        (prob,) = session.run(None, {"depth": d, "target": t})
        prob = per_object_mean(prob[0, 0], test.instances[test.scene_of[i]], test.target_id[i])
        pred = (prob >= threshold) & (test.target[i] == 0)
        truth = test.label[i] == 1
        counts = [int((pred & truth).sum()), int((pred & ~truth).sum()),
                  int((~pred & truth).sum()), int((~pred & ~truth).sum())]
        tp, fp, fn, tn = tp + counts[0], fp + counts[1], fn + counts[2], tn + counts[3]
        acc = by_arrangement.setdefault(str(test.arrangement[i]), [0, 0, 0, 0, 0])
        for k in range(4):
            acc[k] += counts[k]
        acc[4] += 1

    def summary(tp, fp, fn, tn):
        return {
            "pixel_accuracy": (tp + tn) / (tp + fp + fn + tn),
            "iou": tp / max(tp + fp + fn, 1),
            "precision": tp / max(tp + fp, 1),
            "recall": tp / max(tp + fn, 1),
        }

    out = {"samples": len(test), **summary(tp, fp, fn, tn)}
    out["by_arrangement"] = {
        k: {"samples": v[4], **summary(*v[:4])} for k, v in sorted(by_arrangement.items())
    }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--work", required=True)
    p.add_argument("--out", required=True, help="the .onnx file to write; the card goes beside")
    p.add_argument("--note", default="", help="anything a reader of the card should know")
    p.add_argument("--threshold", type=float, default=0.5,
                   help="the shipped threshold (the calibration moves the best one here)")
    args = p.parse_args()

    manifest = read_manifest(args.data)
    size = manifest["size"]
    best = torch.load(os.path.join(args.work, "best.pt"), map_location="cpu", weights_only=False)
    ckpt = torch.load(os.path.join(args.work, "checkpoint.pt"), map_location="cpu",
                      weights_only=False)
    # Checkpoints from before --width existed were all of the first size.
    width = ckpt["args"].get("width", 1.0)
    net = CollapseNet(width)
    net.load_state_dict(best["model"])
    net.eval()
    calibration = choose_threshold(net, args.data)
    model = Exported(net, calibration["raw_threshold"]).eval()
    example = (torch.zeros(1, 1, size, size), torch.zeros(1, 1, size, size))
    tmp = args.out + ".tmp"
    torch.onnx.export(model, example, tmp, input_names=["depth", "target"],
                      output_names=["collapse"], opset_version=OPSET, dynamo=False,
                      do_constant_folding=True)
    os.replace(tmp, args.out)

    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    session = ort.InferenceSession(args.out, so, providers=["CPUExecutionProvider"])
    test = split_metrics(session, args.data, "test", args.threshold)
    validation = split_metrics(session, args.data, "val", args.threshold)

    counts = {}
    for split in ("train", "val", "test"):
        counts[split] = len(load_split(args.data, split))
    with open(args.out, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    state = ckpt["state"]
    train_args = ckpt["args"]
    # Checkpoints from before --schedule existed were all trained on the plateau schedule.
    schedule = train_args.get("schedule", "plateau")
    data_name = os.path.basename(os.path.normpath(args.data))
    loss = "focal, alpha_1 = 0.25, alpha_0 = 0.75, gamma = 2 (paper 000 eq. 1)"
    object_loss = train_args.get("object_loss", 0.0)
    if object_loss:
        loss += f", plus {object_loss} times the same on the per-object mean probabilities"
    # A fine-tuned run starts from another run's weights, which its own commands do not make.
    init = train_args.get("init")
    init_flag = f" --init {init}" if init else ""
    card = {
        "format": "cairn-collapse-model/1",
        "model": os.path.basename(args.out),
        "sha256": digest,
        "architecture": "two-branch encoder-decoder (depth branch, target-mask branch, "
                        "concatenated, decoder with skip connections from both), "
                        f"{parameters(net)} parameters, width {width}",
        "input": {
            "size": size,
            "depth": {
                "name": "depth",
                "shape": [1, 1, size, size],
                "unit": "mm",
                "near_mm": NEAR_MM,
                "far_mm": FAR_MM,
                "normalisation": "x = clamp((far_mm - d) / (far_mm - near_mm), 0, 1); "
                                 "x = 0 where d = 0 (no return)",
                "resampling": "nearest, the source pixel under each output pixel's centre",
            },
            "target": {"name": "target", "shape": [1, 1, size, size],
                       "values": "1 on the target object's pixels, 0 elsewhere"},
        },
        "output": {"name": "collapse", "shape": [1, 1, size, size],
                   "values": "probability that the pixel's object moves more than "
                             f"{manifest['collapse_threshold_mm']} mm when the target is "
                             "pulled out"},
        "threshold": args.threshold,
        "calibration": {
            **calibration,
            "how": "the raw threshold with the best IoU on the validation split; the graph "
                   "subtracts logit(raw_threshold) before its sigmoid, so that it falls at 0.5",
        },
        "opset": OPSET,
        "dataset": {
            "seed": manifest["seed"],
            "count": manifest["count"],
            "size": size,
            "samples": counts,
            "arrangements": manifest["arrangements"],
            "objects": manifest["objects"],
            "generator": manifest["generator"],
        },
        "training": {
            "loss": loss,
            "optimizer": "Adam",
            "initial_weights": init or "random (seeded)",
            "width": width,
            "lr": train_args["lr"],
            "schedule": schedule,
            "batch": train_args["batch"],
            "seed": train_args["seed"],
            "epochs": state["epoch"],
            "best_epoch": best["epoch"],
            "early_stopping_patience": train_args["patience"],
            "augmentation": {
                "mirror": "left-right, half the samples",
                "shift_px": train_args.get("shift", 0),
            },
            "history": state["history"],
            "note": args.note,
            "torch": torch.__version__,
        },
        "metrics": {
            "threshold": args.threshold,
            "validation": validation,
            "test": test,
            "during_training": "validation loss and metrics at the raw 0.5, per pixel, and "
                               "the per-object IoU at the best raw threshold of a coarse "
                               "grid, are in training.history",
        },
        "reproduce": [
            f"cairn dataset --out {data_name} --count {manifest['count']} "
            f"--seed {manifest['seed']} --size {size}",
            "pip install -r training/requirements.txt",
            f"python training/train.py --data {data_name} --work run "
            f"--batch {train_args['batch']} --lr {train_args['lr']} --seed {train_args['seed']}"
            f" --patience {train_args['patience']} --epochs {train_args['epochs']}"
            f" --schedule {schedule}"
            f" --lr-factor {train_args.get('lr_factor', 0.3)}"
            f" --shift {train_args.get('shift', 0)} --width {width}"
            f"{f' --object-loss {object_loss}' if object_loss else ''}{init_flag}",
            f"python training/export.py --data {data_name} --work run --out {args.out}",
        ],
    }
    card_path = os.path.splitext(args.out)[0] + ".json"
    with open(card_path + ".tmp", "w") as f:
        json.dump(card, f, indent=2)
        f.write("\n")
    os.replace(card_path + ".tmp", card_path)
    print(json.dumps({"model": args.out, "card": card_path, "test": test}, indent=2))


if __name__ == "__main__":
    main()
