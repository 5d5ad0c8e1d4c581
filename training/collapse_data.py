"""Reads a dataset written by `cairn dataset` (format in docs/dataset.md) into arrays.

Depth is normalised here exactly as Cairn's learned predictor does before inference
(core/src/collapse/learned/input.rs, `DepthNormalisation`): near objects 1, far ones 0, linear
between NEAR_MM and FAR_MM, clamped, and no return (0 mm) is 0. The values travel to Cairn in the
model card, so the two sides cannot drift apart.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
from PIL import Image

FORMAT = "cairn-collapse-dataset/1"
# The shelf's surfaces lie between 0.40 and 0.68 m from the default camera; the margin keeps a
# camera set up a little nearer or farther inside the range.
NEAR_MM = 350.0
FAR_MM = 750.0


def normalise_depth(depth_mm: np.ndarray) -> np.ndarray:
    d = depth_mm.astype(np.float32)
    x = np.clip((np.float32(FAR_MM) - d) / np.float32(FAR_MM - NEAR_MM), 0.0, 1.0)
    x[depth_mm == 0] = 0.0
    return x.astype(np.float32)


def per_object_mean(prob: np.ndarray, instances: np.ndarray, target_id: int) -> np.ndarray:
    """Each object's pixels set to the mean of `prob` over them; background and target 0. The
    step Cairn's predictor applies after the network (input.rs, `per_object_mean`)."""
    ids = instances.astype(np.int64).ravel()
    sums = np.bincount(ids, weights=prob.astype(np.float64).ravel())
    counts = np.bincount(ids)
    mean = sums / np.maximum(counts, 1)
    mean[0] = 0.0
    if target_id < len(mean):
        mean[target_id] = 0.0
    return mean[ids].reshape(prob.shape).astype(np.float32)


@dataclass
class Split:
    """One split held in memory: depth and instance masks per scene, masks per sample."""

    depth: np.ndarray  # (scenes, S, S) uint16 millimetres
    instances: np.ndarray  # (scenes, S, S) uint16 object ids; empty when the dataset has none
    scene_of: np.ndarray  # (samples,) index into depth and instances
    target_id: np.ndarray  # (samples,) the target's object id
    target: np.ndarray  # (samples, S, S) uint8 0/1
    label: np.ndarray  # (samples, S, S) uint8 0/1
    arrangement: np.ndarray  # (samples,) str

    @property
    def has_instances(self) -> bool:
        return self.instances.ndim == 3

    def __len__(self) -> int:
        return len(self.scene_of)


def read_manifest(root: str) -> dict:
    path = os.path.join(root, "dataset.json")
    with open(path) as f:
        manifest = json.load(f)
    if manifest.get("format") != FORMAT:
        raise ValueError(f"{path}: format is {manifest.get('format')!r}, expected {FORMAT!r}")
    return manifest


def read_index(root: str) -> list[dict]:
    manifest = read_manifest(root)
    shards = manifest["shards"]
    samples = []
    for i in range(shards):
        path = os.path.join(root, f"index-{i:03}-of-{shards:03}.jsonl")
        if not os.path.exists(path):
            raise FileNotFoundError(f"{path}: shard {i} of {shards} is missing")
        with open(path) as f:
            samples.extend(json.loads(line) for line in f if line.strip())
    samples.sort(key=lambda s: (s["scene"], s["target"]))
    return samples


def _binary(path: str) -> np.ndarray:
    return (np.asarray(Image.open(path)) >= 128).astype(np.uint8)


def load_split(root: str, split: str, cache: bool = True) -> Split:
    """Loads one split, caching the decoded arrays in ROOT/cache-v2-SPLIT.npz for the next run."""
    cache_path = os.path.join(root, f"cache-v2-{split}.npz")
    index_mtime = max(
        os.path.getmtime(os.path.join(root, f)) for f in os.listdir(root) if f.startswith("index-")
    )
    if cache and os.path.exists(cache_path) and os.path.getmtime(cache_path) > index_mtime:
        z = np.load(cache_path, allow_pickle=False)
        return Split(z["depth"], z["instances"], z["scene_of"], z["target_id"], z["target"],
                     z["label"], z["arrangement"])
    samples = [s for s in read_index(root) if s["split"] == split]
    if not samples:
        raise ValueError(f"{root}: no samples in split {split!r}")
    depth_files: dict[str, int] = {}
    masks_files: list[str] = []
    for s in samples:
        if s["depth"] not in depth_files:
            depth_files[s["depth"]] = len(depth_files)
            masks_files.append(s.get("masks"))
    depth = np.stack(
        [np.asarray(Image.open(os.path.join(root, f)), dtype=np.uint16) for f in depth_files]
    )
    # Plain training needs no instance masks; the per-object loss and scoring as the predictor
    # answers do.
    if all(masks_files):
        instances = np.stack(
            [np.asarray(Image.open(os.path.join(root, f)), dtype=np.uint16) for f in masks_files]
        )
    else:
        instances = np.zeros((0,), dtype=np.uint16)
    scene_of = np.array([depth_files[s["depth"]] for s in samples], dtype=np.int64)
    target_id = np.array([s["target"] for s in samples], dtype=np.int64)
    target = np.stack([_binary(os.path.join(root, s["target_mask"])) for s in samples])
    label = np.stack([_binary(os.path.join(root, s["label"])) for s in samples])
    arrangement = np.array([s["arrangement"] for s in samples])
    if cache:
        tmp = cache_path + ".tmp.npz"
        np.savez(tmp, depth=depth, instances=instances, scene_of=scene_of, target_id=target_id,
                 target=target, label=label, arrangement=arrangement)
        os.replace(tmp, cache_path)
    return Split(depth, instances, scene_of, target_id, target, label, arrangement)
