"""Trains the collapse network on a dataset written by `cairn dataset`.

    python training/train.py --data DATA --work RUN

Checkpoints every epoch into RUN/checkpoint.pt (and the best by validation loss into
RUN/best.pt), logs to RUN/train.log, and with --resume carries on from RUN/checkpoint.pt where a
stopped run left off: same shuffles, same optimiser state. Works on a CPU; uses a GPU when one is
there and --device asks for it, but nothing depends on one.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import random
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from collapse_data import Split, load_split, normalise_depth  # noqa: E402
from collapse_model import (  # noqa: E402
    CollapseNet, focal_loss, focal_loss_prob, object_pooled, parameters)

log = logging.getLogger("train")


def shifted(images: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """`images` (N, S, S) moved down by dy and right by dx pixels, zero where nothing moved in
    (no return in depth, nothing in a mask)."""
    out = np.zeros_like(images)
    s = images.shape[1]
    out[:, max(dy, 0):s + min(dy, 0), max(dx, 0):s + min(dx, 0)] = \
        images[:, max(-dy, 0):s + min(-dy, 0), max(-dx, 0):s + min(-dx, 0)]
    return out


def batch(split: Split, depth: np.ndarray, idx: np.ndarray, flip: np.ndarray | None, device,
          shift: tuple[int, int] = (0, 0)):
    """Tensors (N, 1, S, S) for depth, target, label and instance ids; `flip` mirrors chosen
    samples left to right, which keeps gravity where it is and so keeps every label valid.
    `shift` moves the whole batch by (dy, dx) pixels: the shelf's crop frames a cell's scenes
    the same way every time, and without it the network can learn where in that frame things
    stand rather than what stands on what."""
    d = depth[split.scene_of[idx]]
    t = split.target[idx].astype(np.float32)
    y = split.label[idx].astype(np.float32)
    ids = (split.instances[split.scene_of[idx]].astype(np.int64) if split.has_instances
           else np.zeros_like(y, dtype=np.int64))
    if flip is not None and flip.any():
        d, t, y, ids = d.copy(), t.copy(), y.copy(), ids.copy()
        for a in (d, t, y, ids):
            a[flip] = a[flip][:, :, ::-1]
    if shift != (0, 0):
        d, t, y, ids = (shifted(a, *shift) for a in (d, t, y, ids))
    as_t = lambda a: torch.from_numpy(np.ascontiguousarray(a)).unsqueeze(1).to(device)  # noqa: E731
    return as_t(d), as_t(t), as_t(y), as_t(ids)


class Counts:
    """Pixel counts at a threshold, summed over a split: the metrics of paper 000 Table 1."""

    def __init__(self):
        self.tp = self.fp = self.fn = self.tn = 0

    def add(self, prob: torch.Tensor, label: torch.Tensor, target: torch.Tensor, threshold=0.5):
        pred = (prob >= threshold) & (target < 0.5)  # the target itself is never painted
        truth = label > 0.5
        self.tp += int((pred & truth).sum())
        self.fp += int((pred & ~truth).sum())
        self.fn += int((~pred & truth).sum())
        self.tn += int((~pred & ~truth).sum())

    def metrics(self) -> dict:
        total = self.tp + self.fp + self.fn + self.tn
        return {
            "pixel_accuracy": (self.tp + self.tn) / max(total, 1),
            "iou": self.tp / max(self.tp + self.fp + self.fn, 1),
            "precision": self.tp / max(self.tp + self.fp, 1),
            "recall": self.tp / max(self.tp + self.fn, 1),
        }


def objective(logits: torch.Tensor, y: torch.Tensor, object_loss: float,
              pooled: torch.Tensor | None = None,
              weight: torch.Tensor | None = None) -> torch.Tensor:
    """The loss trained on: eq. 1 per pixel, plus `object_loss` times eq. 1 on the per-object
    means (`object_pooled`'s answer, needed only when `object_loss` is not 0)."""
    loss = focal_loss(logits, y)
    if object_loss:
        loss = loss + object_loss * focal_loss_prob(pooled, y, weight)
    return loss


# Raw thresholds at which the per-object answer is scored; export.py calibrates more finely.
OBJECT_THRESHOLDS = [round(0.15 + 0.05 * i, 2) for i in range(10)]


@torch.no_grad()
def evaluate(net, split: Split, depth: np.ndarray, device, object_loss: float = 0.0,
             batch_size=64) -> dict:
    """Pixel metrics at 0.5 and the loss trained on (with its per-object term when
    `object_loss` weighs one in); and, where the split has instance masks, the IoU of
    the per-object answer (what Cairn's predictor gives) at the best of OBJECT_THRESHOLDS."""
    net.eval()
    counts = Counts()
    by_threshold = {th: Counts() for th in OBJECT_THRESHOLDS}
    loss_sum = 0.0
    for start in range(0, len(split), batch_size):
        idx = np.arange(start, min(start + batch_size, len(split)))
        d, t, y, ids = batch(split, depth, idx, None, device)
        logits = net(d, t)
        prob = torch.sigmoid(logits)
        counts.add(prob, y, t)
        pooled = weight = None
        if split.has_instances:
            pooled, weight = object_pooled(prob, ids, t)
            for th, c in by_threshold.items():
                c.add(pooled * weight, y, t, th)
        loss_sum += float(objective(logits, y, object_loss, pooled, weight)) * len(idx)
    out = counts.metrics()
    out["loss"] = loss_sum / len(split)
    if split.has_instances:
        th, best = max(((th, c.metrics()) for th, c in by_threshold.items()),
                       key=lambda tc: tc[1]["iou"])
        out["object_iou"] = best["iou"]
        out["object_threshold"] = th
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True, help="dataset folder written by `cairn dataset`")
    p.add_argument("--work", required=True, help="folder for checkpoints and logs")
    p.add_argument("--epochs", type=int, default=40, help="most epochs (paper 000: 100)")
    p.add_argument("--patience", type=int, default=4,
                   help="stop after this many epochs without a better validation loss")
    p.add_argument("--batch", type=int, default=24, help="batch size (paper 000: 24)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (paper 000: 0.001)")
    p.add_argument("--schedule", choices=["cosine", "plateau"], default="cosine",
                   help="cosine: the rate falls from --lr to 0 over --epochs, batch by batch; "
                        "plateau: it is multiplied by --lr-factor after two epochs without a "
                        "better validation loss")
    p.add_argument("--lr-factor", type=float, default=0.3,
                   help="the plateau schedule's multiplier")
    p.add_argument("--shift", type=int, default=0,
                   help="move each batch by up to this many pixels each way (0: off)")
    p.add_argument("--width", type=float, default=1.0,
                   help="scale every layer's width by this (1: the shipped size); the cost "
                        "per heatmap grows about with its square")
    p.add_argument("--object-loss", type=float, default=0.0,
                   help="add this weight times eq. 1 on the per-object mean probabilities, "
                        "the answer Cairn's predictor gives (0: pixels only)")
    p.add_argument("--init", help="start from this checkpoint's weights (a fresh optimiser "
                                  "and schedule), e.g. to fine-tune a trained model")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="CPU threads (0: all cores)")
    p.add_argument("--device", default="cpu", help="cpu, or cuda when there is a GPU")
    p.add_argument("--max-minutes", type=float, default=0,
                   help="stop cleanly after the epoch that passes this much time (0: no limit)")
    p.add_argument("--resume", action="store_true", help="continue from WORK/checkpoint.pt")
    args = p.parse_args()

    os.makedirs(args.work, exist_ok=True)
    logging.basicConfig(
        level=logging.INFO,
        format="%(asctime)s %(message)s",
        handlers=[logging.StreamHandler(sys.stdout),
                  logging.FileHandler(os.path.join(args.work, "train.log"))],
    )
    if args.threads:
        torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    device = torch.device(args.device)

    t0 = time.time()
    train, val = load_split(args.data, "train"), load_split(args.data, "val")
    train_depth = normalise_depth(train.depth)
    val_depth = normalise_depth(val.depth)
    log.info("data: %d train, %d val samples (%.1f s to load)", len(train), len(val),
             time.time() - t0)

    net = CollapseNet(args.width).to(device)
    resuming = args.resume and os.path.exists(os.path.join(args.work, "checkpoint.pt"))
    if args.init and not resuming:
        net.load_state_dict(torch.load(args.init, map_location=device,
                                       weights_only=False)["model"])
        log.info("weights from %s", args.init)
    if args.object_loss and not train.has_instances:
        sys.exit(f"{args.data}: --object-loss needs the instance masks, and the dataset has none")
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    batches = (len(train) + args.batch - 1) // args.batch
    if args.schedule == "cosine":
        # A rate annealed to 0 over a fixed number of epochs ends on a settled model; the first
        # shipped model, on the plateau schedule, had its best epoch at the starting rate.
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=args.epochs * batches)
    else:
        # The rate drops when the validation loss stalls; early stopping ends the run after
        # --patience epochs without improvement, so a drop gets a chance to pay off first.
        schedule = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=args.lr_factor,
                                                              patience=1)
    state = {"epoch": 0, "best_val_loss": float("inf"), "best_epoch": 0, "stale": 0,
             "history": []}
    ckpt_path = os.path.join(args.work, "checkpoint.pt")
    if args.resume and os.path.exists(ckpt_path):
        ckpt = torch.load(ckpt_path, map_location=device, weights_only=False)
        trained_with = ckpt.get("args", {}).get("schedule", "plateau")
        if trained_with != args.schedule:
            sys.exit(f"{ckpt_path}: trained with --schedule {trained_with}; resume with the same "
                     f"schedule (asked for {args.schedule})")
        trained_width = ckpt.get("args", {}).get("width", 1.0)
        if trained_width != args.width:
            sys.exit(f"{ckpt_path}: trained with --width {trained_width}; resume with the same "
                     f"width (asked for {args.width})")
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        state = ckpt["state"]
        if "schedule" in ckpt:
            schedule.load_state_dict(ckpt["schedule"])
        elif args.schedule == "plateau":  # a checkpoint from before the schedule: replay it
            for row in state["history"]:
                schedule.step(row["val_loss"])
        log.info("resumed after epoch %d (best validation loss %.5f at epoch %d)",
                 state["epoch"], state["best_val_loss"], state["best_epoch"])
    log.info("model: %d parameters; batch %d, lr %g, threads %d", parameters(net), args.batch,
             args.lr, torch.get_num_threads())

    started = time.time()
    while state["epoch"] < args.epochs and state["stale"] < args.patience:
        epoch = state["epoch"] + 1
        # The epoch's shuffle and flips depend on the seed and the epoch only, so a resumed run
        # sees what an unbroken one would have.
        rng = np.random.default_rng(args.seed * 1000 + epoch)
        order = rng.permutation(len(train))
        flips = rng.random(len(train)) < 0.5
        shifts = rng.integers(-args.shift, args.shift + 1, size=(batches, 2))
        net.train()
        lr_at_start = opt.param_groups[0]["lr"]
        loss_sum, seen = 0.0, 0
        epoch_start = tick = time.time()
        for b in range(batches):
            idx = order[b * args.batch:(b + 1) * args.batch]
            d, t, y, ids = batch(train, train_depth, idx, flips[idx], device,
                                 (int(shifts[b, 0]), int(shifts[b, 1])))
            opt.zero_grad(set_to_none=True)
            logits = net(d, t)
            pooled, weight = (object_pooled(torch.sigmoid(logits), ids, t) if args.object_loss
                              else (None, None))
            loss = objective(logits, y, args.object_loss, pooled, weight)
            loss.backward()
            opt.step()
            if args.schedule == "cosine":
                schedule.step()
            loss_sum += loss.item() * len(idx)
            seen += len(idx)
            if time.time() - tick > 60 or b + 1 == batches:
                log.info("epoch %d: %d/%d samples, loss %.5f, %.0f samples/s", epoch, seen,
                         len(order), loss_sum / seen, seen / (time.time() - epoch_start))
                tick = time.time()
        val_metrics = evaluate(net, val, val_depth, device, args.object_loss)
        row = {"epoch": epoch, "lr": lr_at_start, "train_loss": loss_sum / seen,
               **{f"val_{k}": v for k, v in val_metrics.items()}}
        if args.schedule == "plateau":
            schedule.step(val_metrics["loss"])
        state["history"].append(row)
        state["epoch"] = epoch
        if val_metrics["loss"] < state["best_val_loss"]:
            state.update(best_val_loss=val_metrics["loss"], best_epoch=epoch, stale=0)
            torch.save({"model": net.state_dict(), "epoch": epoch, "metrics": row},
                       os.path.join(args.work, "best.pt.tmp"))
            os.replace(os.path.join(args.work, "best.pt.tmp"), os.path.join(args.work, "best.pt"))
        else:
            state["stale"] += 1
        torch.save({"model": net.state_dict(), "optimizer": opt.state_dict(),
                    "schedule": schedule.state_dict(), "state": state, "args": vars(args)},
                   ckpt_path + ".tmp")
        os.replace(ckpt_path + ".tmp", ckpt_path)
        with open(os.path.join(args.work, "history.json"), "w") as f:
            json.dump(state["history"], f, indent=1)
        log.info("epoch %d done: train loss %.5f, val loss %.5f, val IoU %.3f, pixel acc %.4f, "
                 "precision %.3f, per-object IoU %.3f at %.2f%s", epoch, row["train_loss"],
                 val_metrics["loss"], val_metrics["iou"], val_metrics["pixel_accuracy"],
                 val_metrics["precision"], val_metrics.get("object_iou", float("nan")),
                 val_metrics.get("object_threshold", float("nan")),
                 " (best)" if state["best_epoch"] == epoch else "")
        if args.max_minutes and time.time() - started > args.max_minutes * 60:
            log.info("time limit reached; --resume carries on")
            break
    log.info("finished: best validation loss %.5f at epoch %d", state["best_val_loss"],
             state["best_epoch"])


if __name__ == "__main__":
    main()
