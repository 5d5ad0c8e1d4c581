"""Reads a Cairn recording back with Rerun's own Python SDK and checks it against the scene
folders it was made from (read here as plain JSON, without Cairn):

    python check_recording.py RECORDING.rrd SCENE_DIR... [--plans N]

For every scene: the entities Cairn promises are there, the 3D boxes and 2D boxes number the
scene's objects, there is one heatmap per object, the support graph has one node per object;
with --plans, every scene has a plan on the `step` timeline and the timeline runs from 0 to
the plan's length. The depth and the masks are the scene's own pixels (compared with its
`depth.png` and `masks.png`, read with Pillow), and the depth is in millimetres. The file carries
a blueprint.
"""

import argparse
import json
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import rerun as rr
from PIL import Image
from rerun.experimental import RrdReader

# Each scene's subtree, relative to /scenes/NAME.
ENTITIES = [
    "camera",
    "camera/image",
    "camera/image/depth",
    "camera/image/colour",
    "camera/image/masks",
    "camera/image/boxes",
    "camera/image/support",
    "camera/image/candidates",
    "boxes",
    "shelf",
    "points",
    "support",
    "support_graph",
]


def entity_name(folder: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", folder.name)


def batches(recording, path):
    for chunk in recording.chunks():
        if chunk.entity_path == path:
            yield chunk.to_record_batch()


def column(batch, suffix):
    """The values of the column of a record batch whose name ends with `suffix` (such as
    `Boxes3D:centers`); empty when the batch has no such column (an entity's chunks may each
    hold different components)."""
    for name in batch.schema.names:
        if name.endswith(suffix):
            return batch.column(name).to_pylist()
    return []


def image_pixels(recording, path, archetype):
    """The pixels of a static 16-bit image entity as a (height, width) array, and its metre
    scale (None when it has none); None when the entity holds no such image."""
    for batch in batches(recording, path):
        buffers = column(batch, f"{archetype}:buffer")
        formats = column(batch, f"{archetype}:format")
        meters = column(batch, f"{archetype}:meter")
        if buffers and buffers[0] and formats and formats[0]:
            fmt = formats[0][0]
            raw = np.frombuffer(bytes(buffers[0][0]), dtype="<u2")
            if raw.size != fmt["width"] * fmt["height"]:
                return None
            meter = meters[0][0] if meters and meters[0] else None
            return raw.reshape(fmt["height"], fmt["width"]), meter
    return None


def compare_image(recording, folder, root, entity, archetype, file, meter, failures):
    logged = image_pixels(recording, f"{root}/camera/image/{entity}", archetype)
    if logged is None:
        failures.append(f"{folder}: {entity} is not a 16-bit {archetype}")
        return
    pixels, logged_meter = logged
    expected = np.asarray(Image.open(folder / file)).astype(np.uint16)
    if pixels.shape != expected.shape:
        failures.append(f"{folder}: {entity} is {pixels.shape}, {file} is {expected.shape}")
    elif not np.array_equal(pixels, expected):
        wrong = int((pixels != expected).sum())
        failures.append(f"{folder}: {entity} differs from {file} in {wrong} pixels")
    if meter is not None and logged_meter != meter:
        failures.append(f"{folder}: {entity} has meter {logged_meter}, expected {meter}")


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("rrd")
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--plans", action="store_true", help="every scene has a plan")
    args = parser.parse_args()
    warnings.simplefilter("ignore", DeprecationWarning)

    failures = []
    reader = RrdReader(args.rrd)
    if not reader.blueprints():
        failures.append("the recording has no blueprint")
    recording = rr.recording.load_recording(args.rrd)
    paths = set(recording.schema().entity_paths())

    for folder in map(Path, args.scenes):
        scene = json.loads((folder / "scene.json").read_text())
        objects = scene["objects"]
        with_boxes = [o for o in objects if "box3d" in o]
        root = f"/scenes/{entity_name(folder)}"
        expected = [f"{root}/{e}" for e in ENTITIES if e != "camera/image/colour" or scene.get("rgb")]
        expected += [f"{root}/camera/image/heatmap/{o['id']}" for o in objects]
        missing = [p for p in expected if p not in paths]
        if missing:
            failures.append(f"{folder}: missing entities {missing}")
            continue

        compare_image(recording, folder, root, "depth", "DepthImage", "depth.png", 1000.0, failures)
        compare_image(
            recording, folder, root, "masks", "SegmentationImage", "masks.png", None, failures
        )

        # The boxes at step 0 are the scene's objects.
        first = None
        for batch in batches(recording, f"{root}/boxes"):
            steps = column(batch, "step")
            centers = column(batch, "Boxes3D:centers")
            for step, c in zip(steps, centers):
                if step == 0 and c is not None:
                    first = c
        if first is None or len(first) != len(with_boxes):
            failures.append(
                f"{folder}: {0 if first is None else len(first)} 3D boxes at step 0, "
                f"the scene has {len(with_boxes)}"
            )
        flat = [
            len(v)
            for b in batches(recording, f"{root}/camera/image/boxes")
            for v in column(b, "Boxes2D:half_sizes")
            if v is not None
        ]
        if flat != [len(objects)]:
            failures.append(f"{folder}: 2D boxes {flat}, the scene has {len(objects)} objects")
        nodes = [
            len(v)
            for b in batches(recording, f"{root}/support_graph")
            for v in column(b, "GraphNodes:node_ids")
            if v is not None
        ]
        if nodes != [len(objects)]:
            failures.append(f"{folder}: graph nodes {nodes}, the scene has {len(objects)}")

        if args.plans:
            steps = sorted(
                {
                    s
                    for b in batches(recording, f"{root}/plan/risk")
                    for s in column(b, "step")
                }
            )
            if not steps or steps != list(range(1, steps[-1] + 1)):
                failures.append(f"{folder}: plan risk logged at steps {steps}")
            else:
                states = {
                    s
                    for b in batches(recording, f"{root}/boxes")
                    for s in column(b, "step")
                }
                if states != set(range(0, steps[-1] + 1)):
                    failures.append(f"{folder}: boxes at steps {sorted(states)}, plan has {steps[-1]}")

    for f in failures:
        print(f"FAIL {f}", file=sys.stderr)
    if failures:
        return 1
    print(f"{args.rrd}: {len(args.scenes)} scenes check out with rerun-sdk {rr.__version__}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
