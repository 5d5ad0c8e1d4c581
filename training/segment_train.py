"""Train the learned segmentation stage (segment_model.py) on generated scenes.

  python training/segment_train.py pack --scenes DIR --out data.npz
  python training/segment_train.py train --data data.npz --work run --epochs 12
  python training/segment_train.py export --work run --out assets/segment-model.onnx
  python training/segment_train.py score --work run --real tests/real

`pack` reduces each scene (depth.png, masks.png, scene.json from `cairn generate`) to half
size the way Cairn does (median of each 2 x 2 block's returns) and keeps it in one array.
`train` randomises what differs between cells on every sample: scale, distance, crop and
mirror, an 8-bit depth window with everything beyond it cut away (as the Collapse-Net frames
are), holes and noise growing with distance. `score` runs the network and the post-processing
on annotated real scenes, for a quick reading; `cairn eval-segmentation` gives the figures.
"""

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from segment_model import SegmentNet, features, targets

CROP = (144, 192)


def reduce_depth(z, k):
    """Median of each k x k block's returns (0 where a block has none)."""
    h, w = z.shape[0] // k, z.shape[1] // k
    blocks = z[: h * k, : w * k].reshape(h, k, w, k).transpose(0, 2, 1, 3).reshape(h, w, k * k)
    masked = np.where(blocks > 0, blocks, np.nan)
    with np.errstate(all="ignore"):
        out = np.nanmedian(masked, axis=2)
    return np.nan_to_num(out, nan=0.0).astype(np.float32)


def pack(args):
    dirs = sorted(Path(args.scenes).iterdir(), key=lambda p: int(p.name) if p.name.isdigit() else 0)
    dirs = [d for d in dirs if (d / "masks.png").exists()]
    zs, ls, fs = [], [], []
    for d in dirs:
        cam = json.load(open(d / "scene.json"))["camera"]
        z = np.array(Image.open(d / "depth.png")).astype(np.float32) / 1000.0
        lab = np.array(Image.open(d / "masks.png"))
        zs.append(reduce_depth(z, 2).astype(np.float16))
        ls.append(lab[::2, ::2].astype(np.uint8))
        fs.append(cam["fx"] / 2.0)
    np.savez(args.out, z=np.stack(zs), labels=np.stack(ls), focal=np.array(fs, np.float32))
    print(f"packed {len(zs)} scenes into {args.out}")


def resize_nearest(a, h, w):
    ys = np.minimum((np.arange(h) * a.shape[0] / h).astype(int), a.shape[0] - 1)
    xs = np.minimum((np.arange(w) * a.shape[1] / w).astype(int), a.shape[1] - 1)
    return a[ys][:, xs]


def augment(z, lab, focal, rng):
    z = z.astype(np.float32).copy()
    lab = lab.copy()
    # Another camera: resolution and field of view (scale), distance and goods' size (depth scale).
    s = rng.uniform(0.55, 1.35)
    h, w = max(16, int(z.shape[0] * s)), max(16, int(z.shape[1] * s))
    z, lab, focal = resize_nearest(z, h, w), resize_nearest(lab, h, w), focal * s
    z *= rng.uniform(0.7, 1.8)
    # Noise growing with the square of the distance, as triangulation's does.
    if rng.random() < 0.5:
        z = np.where(z > 0, z + rng.normal(0, rng.uniform(0, 0.003), z.shape) * z * z, 0)
    # An 8-bit window over the goods: beyond it nothing, within it 255 steps.
    goods = (lab > 0) & (z > 0)
    if rng.random() < 0.4 and goods.sum() > 50:
        near = np.percentile(z[goods], 1) - rng.uniform(0.0, 0.08)
        far = near + rng.uniform(0.12, 0.4)
        outside = (z <= near) | (z >= far)
        z[outside] = 0
        lab[outside] = 0
        step = (far - near) / 255.0
        z = np.where(z > 0, near + np.round((z - near) / step) * step, 0)
    # Holes: blobs with no return (dark print, gloss) and scattered dropped pixels.
    if rng.random() < 0.4:
        yy, xx = np.mgrid[0:h, 0:w]
        for _ in range(rng.integers(1, 12)):
            cy, cx = rng.uniform(0, h), rng.uniform(0, w)
            ry, rx = rng.uniform(2, h / 8), rng.uniform(2, w / 8)
            z[((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 < 1] = 0
    if rng.random() < 0.3:
        z[rng.random(z.shape) < rng.uniform(0, 0.25)] = 0
    # Print on a face: stripes of holes across one object, as dark text and barcodes give.
    ids = np.unique(lab[lab > 0])
    if rng.random() < 0.35 and len(ids):
        yy, xx = np.mgrid[0:h, 0:w]
        angle, period = rng.uniform(0, np.pi), rng.uniform(2, 10)
        phase = np.cos(angle) * xx + np.sin(angle) * yy
        stripes = np.sin(phase * 2 * np.pi / period) > rng.uniform(-0.5, 0.7)
        z[(lab == rng.choice(ids)) & stripes] = 0
    # Crop or pad to the training size, mirrored half the time.
    ch, cw = CROP
    oz, ol = np.zeros(CROP, np.float32), np.zeros(CROP, np.uint8)
    y0 = rng.integers(0, max(1, h - ch + 1))
    x0 = rng.integers(0, max(1, w - cw + 1))
    py = rng.integers(0, max(1, ch - h + 1))
    px = rng.integers(0, max(1, cw - w + 1))
    part_z = z[y0 : y0 + ch, x0 : x0 + cw]
    part_l = lab[y0 : y0 + ch, x0 : x0 + cw]
    oz[py : py + part_z.shape[0], px : px + part_z.shape[1]] = part_z
    ol[py : py + part_l.shape[0], px : px + part_l.shape[1]] = part_l
    if rng.random() < 0.5:
        oz, ol = oz[:, ::-1].copy(), ol[:, ::-1].copy()
    return oz, ol, focal


class Samples(torch.utils.data.Dataset):
    def __init__(self, data, indices, seed):
        self.z, self.labels, self.focal = data["z"], data["labels"], data["focal"]
        self.indices, self.seed = indices, seed
        self.epoch = 0

    def __len__(self):
        return len(self.indices)

    def __getitem__(self, k):
        i = self.indices[k]
        rng = np.random.default_rng((self.seed, self.epoch, int(i)))
        z, lab, focal = augment(self.z[i], self.labels[i], float(self.focal[i]), rng)
        goods, boundary = targets(lab)
        return (
            torch.from_numpy(features(z, focal)),
            torch.from_numpy(np.stack([goods, boundary]).astype(np.float32)),
        )


def loss_of(logits, target):
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    goods = bce(logits[:, 0], target[:, 0])
    boundary = bce(logits[:, 1], target[:, 1], pos_weight=torch.tensor(3.0))
    return goods + boundary


def train(args):
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    data = dict(np.load(args.data))
    n = len(data["z"])
    order = np.random.default_rng(args.seed).permutation(n)
    held = max(1, n // 20)
    train_set = Samples(data, order[held:], args.seed)
    val_set = Samples(data, order[:held], args.seed + 1)
    loader = torch.utils.data.DataLoader(train_set, batch_size=args.batch, shuffle=True, num_workers=0)
    model = SegmentNet(args.width).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    start, steps_total = 0, args.epochs * len(loader)
    if args.init and not (work / "checkpoint.pt").exists():
        # Carry on from another run's weights and optimiser with the schedule started afresh.
        state = torch.load(args.init)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimiser"])
        for g in opt.param_groups:
            g["lr"] = args.lr
        print(f"starting from {args.init}")
    elif (work / "checkpoint.pt").exists():
        state = torch.load(work / "checkpoint.pt")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimiser"])
        start = state["epoch"] + 1
        print(f"resuming after epoch {start}")
    for epoch in range(start, args.epochs):
        model.train()
        train_set.epoch = epoch
        t0, total, seen = time.time(), 0.0, 0
        for b, (x, y) in enumerate(loader):
            step = epoch * len(loader) + b
            for g in opt.param_groups:
                g["lr"] = args.lr * 0.5 * (1 + math.cos(math.pi * step / steps_total))
            loss = loss_of(model(x.to(memory_format=torch.channels_last)), y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(x)
            seen += len(x)
        model.eval()
        with torch.no_grad():
            val = [loss_of(model(x[None]), y[None]).item() for x, y in val_set]
        rate = seen / (time.time() - t0)
        print(f"epoch {epoch}: train {total / seen:.4f} val {np.mean(val):.4f} ({rate:.1f} samples/s)", flush=True)
        torch.save({"model": model.state_dict(), "optimiser": opt.state_dict(), "epoch": epoch,
                    "width": args.width}, work / "checkpoint.tmp")
        os.replace(work / "checkpoint.tmp", work / "checkpoint.pt")


def load(work):
    state = torch.load(Path(work) / "checkpoint.pt")
    model = SegmentNet(state["width"])
    model.load_state_dict(state["model"])
    return model.eval()


def export(args):
    model = load(args.work)
    x = torch.zeros(1, 4, 240, 320)
    torch.onnx.export(model, x, args.out, input_names=["features"], output_names=["logits"],
                      dynamic_axes={"features": {2: "height", 3: "width"}, "logits": {2: "height", 3: "width"}},
                      opset_version=17, dynamo=False)
    print(f"wrote {args.out}")


def cut(goods, boundary, min_core=6):
    """The objects of a goods and a boundary map, near what perception/learned.rs does: there a
    goods pixel joins the core it reaches first through goods, here the nearest core in a
    straight line, so `score` is a quick reading and `cairn eval-segmentation` the figure."""
    from scipy import ndimage

    cores, n = ndimage.label(goods & ~boundary)
    sizes = ndimage.sum(np.ones_like(cores), cores, range(1, n + 1))
    for k, s in enumerate(sizes, 1):
        if s < min_core:
            cores[cores == k] = 0
    _, (iy, ix) = ndimage.distance_transform_edt(cores == 0, return_indices=True)
    out = np.where(goods, cores[iy, ix], 0)
    return out


def score(args):
    model = load(args.work)
    rows = []
    for d in sorted(p for p in Path(args.real).glob("*/*") if (p / "masks.png").exists()):
        cam = json.load(open(d / "scene.json"))["camera"]
        zf = np.array(Image.open(d / "depth.png")).astype(np.float32) / 1000.0
        truth = np.array(Image.open(d / "masks.png")).astype(int)
        k = max(1, round(math.sqrt(zf.size / (640 * 480)))) * 2
        z = reduce_depth(zf, k)
        h, w = (z.shape[0] // 16) * 16, (z.shape[1] // 16) * 16
        z = z[:h, :w]
        with torch.no_grad():
            p = torch.sigmoid(model(torch.from_numpy(features(z, cam["fx"] / k))[None]))[0].numpy()
        lab = cut(p[0] > args.goods, p[1] > args.boundary)
        full = np.zeros_like(truth)
        up = np.kron(lab, np.ones((k, k), int))
        full[: up.shape[0], : up.shape[1]] = up
        full[zf == 0] = 0
        # Cairn drops objects under 300 pixels at the working resolution (half the network's).
        least = 300 * (k // 2) ** 2
        ids = [i for i in np.unique(full) if i and (full == i).sum() >= least]
        tids = [i for i in np.unique(truth) if i]
        ious = []
        for t in tids:
            tm = truth == t
            best = max([((tm & (full == f)).sum() / (tm | (full == f)).sum()) for f in ids] or [0])
            ious.append(best)
        rows.append((d.name, len(ids), len(tids), float(np.mean(ious))))
        print(f"{d.name}: found {len(ids)} true {len(tids)} iou {np.mean(ious):.3f}")
    right = np.mean([r[1] == r[2] for r in rows])
    print(f"count right {right:.3f} mean iou {np.mean([r[3] for r in rows]):.3f}")


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("pack")
    p.add_argument("--scenes", required=True)
    p.add_argument("--out", required=True)
    t = sub.add_parser("train")
    t.add_argument("--data", required=True)
    t.add_argument("--work", required=True)
    t.add_argument("--epochs", type=int, default=12)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--lr", type=float, default=3e-3)
    t.add_argument("--width", type=float, default=1.0)
    t.add_argument("--threads", type=int, default=os.cpu_count())
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--init", help="a checkpoint whose weights and optimiser to start from")
    e = sub.add_parser("export")
    e.add_argument("--work", required=True)
    e.add_argument("--out", required=True)
    s = sub.add_parser("score")
    s.add_argument("--work", required=True)
    s.add_argument("--real", required=True)
    s.add_argument("--goods", type=float, default=0.5)
    s.add_argument("--boundary", type=float, default=0.5)
    args = ap.parse_args()
    {"pack": pack, "train": train, "export": export, "score": score}[args.cmd](args)


if __name__ == "__main__":
    main()
