"""An MCAP recording written by the MCAP project's own Python writer, imported by Cairn.

Usage: mcap_roundtrip.py CAIRN SCENE_DIR WORK_DIR

Writes WORK_DIR/cell.mcap with ROS 2 topics as a camera driver publishes them: two depth frames
(sensor_msgs/msg/Image, 16UC1 and 32FC1), a colour frame (rgb8) and camera info, all
CDR-encoded in zstd-compressed chunks. Then runs `cairn import` on it and checks that the depth
values, the colour and the intrinsics come back exactly, that the frame chosen by --frame and by
--time is the right one, and that a truncated recording and one without depth fail with an
error naming the file.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer
from PIL import Image

TIME = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

IMAGE = (
    """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
"""
    + TIME
)

CAMERA_INFO = (
    """std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
sensor_msgs/RegionOfInterest roi
"""
    + TIME
    + """================================================================================
MSG: sensor_msgs/RegionOfInterest
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
"""
)

T0 = 1_700_000_000_000_000_000
FRAME_GAP = 100_000_000  # 10 Hz


def header(t, frame_id):
    return {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": frame_id}


def fail(message):
    print(f"mcap round trip: FAIL: {message}", file=sys.stderr)
    sys.exit(1)


def write_recording(path, depth_mm, rgb, camera, with_depth=True):
    h, w = depth_mm.shape
    fx, fy, cx, cy = camera["fx"], camera["fy"], camera["cx"], camera["cy"]
    with open(path, "wb") as f:
        writer = Writer(f)
        image_schema = writer.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        info_schema = writer.register_msgdef("sensor_msgs/msg/CameraInfo", CAMERA_INFO)
        info = {
            "header": header(T0, "camera_depth_optical_frame"),
            "height": h,
            "width": w,
            "distortion_model": "plumb_bob",
            "d": [0.0] * 5,
            "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            "binning_x": 0,
            "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
        }
        writer.write_message("/camera/depth/camera_info", info_schema, info, log_time=T0)
        writer.write_message(
            "/camera/color/image_raw",
            image_schema,
            {
                "header": header(T0, "camera_color_optical_frame"),
                "height": h,
                "width": w,
                "encoding": "rgb8",
                "is_bigendian": 0,
                "step": w * 3,
                "data": rgb.tobytes(),
            },
            log_time=T0,
        )
        if with_depth:
            # Frame 0 in millimetres; frame 1, 100 ms later, in metres as float and 10 mm nearer.
            writer.write_message(
                "/camera/depth/image_raw",
                image_schema,
                {
                    "header": header(T0, "camera_depth_optical_frame"),
                    "height": h,
                    "width": w,
                    "encoding": "16UC1",
                    "is_bigendian": 0,
                    "step": w * 2,
                    "data": depth_mm.astype("<u2").tobytes(),
                },
                log_time=T0,
            )
            metres = np.where(depth_mm > 0, (depth_mm.astype(np.float64) - 10.0) / 1000.0, np.nan)
            writer.write_message(
                "/camera/depth/image_raw",
                image_schema,
                {
                    "header": header(T0 + FRAME_GAP, "camera_depth_optical_frame"),
                    "height": h,
                    "width": w,
                    "encoding": "32FC1",
                    "is_bigendian": 0,
                    "step": w * 4,
                    "data": metres.astype("<f4").tobytes(),
                },
                log_time=T0 + FRAME_GAP,
            )
        writer.finish()


def cairn_import(cairn, recording, out, *extra, expect_ok=True):
    run = subprocess.run(
        [cairn, "import", str(recording), "--out", str(out), "--json", *extra],
        capture_output=True,
        text=True,
    )
    if expect_ok and run.returncode != 0:
        fail(f"cairn import {recording} {' '.join(extra)} failed: {run.stderr.strip()}")
    if not expect_ok:
        if run.returncode == 0:
            fail(f"cairn import {recording} succeeded but should not have")
        return run.stderr
    return json.loads(run.stdout)


def main():
    cairn, scene_dir, work = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
    work.mkdir(parents=True, exist_ok=True)
    depth_mm = np.array(Image.open(scene_dir / "depth.png"), dtype=np.uint16)
    rgb = np.array(Image.open(scene_dir / "rgb.png").convert("RGB"), dtype=np.uint8)
    camera = json.loads((scene_dir / "scene.json").read_text())["camera"]
    recording = work / "cell.mcap"
    write_recording(recording, depth_mm, rgb, camera)

    # Frame 0: 16UC1, exact to the millimetre.
    out0 = work / "frame0"
    doc = cairn_import(cairn, recording, out0)
    got = np.array(Image.open(out0 / "depth.png"), dtype=np.uint16)
    if got.shape != depth_mm.shape or not np.array_equal(got, depth_mm):
        fail(f"frame 0 depth differs in {int(np.sum(got != depth_mm))} pixels")
    got_rgb = np.array(Image.open(out0 / "rgb.png").convert("RGB"), dtype=np.uint8)
    if not np.array_equal(got_rgb, rgb):
        fail("colour differs")
    imported = json.loads((out0 / "scene.json").read_text())["camera"]
    for key in ("width", "height", "fx", "fy", "cx", "cy"):
        if abs(imported[key] - camera[key]) > 1e-9:
            fail(f"intrinsics: {key} is {imported[key]}, was written as {camera[key]}")
    if doc["warnings"]:
        fail(f"unexpected warnings: {doc['warnings']}")
    # The frame is the scene's own render with its colour: segmentation finds every box of it,
    # as it does importing the scene's depth.png and rgb.png directly.
    boxes = len(json.loads((scene_dir / "scene.json").read_text())["objects"])
    if len(doc["objects"]) != boxes:
        fail(f"{len(doc['objects'])} objects segmented from the imported frame, not {boxes}")

    # Frame 1, chosen by index and by time: 32FC1 in metres, 10 mm nearer.
    expected = np.where(depth_mm > 0, depth_mm.astype(np.int32) - 10, 0)
    for extra in (["--frame", "1"], ["--time", str(T0 + FRAME_GAP - 1000)]):
        out1 = work / ("frame1" + extra[0])
        cairn_import(cairn, recording, out1, *extra)
        got = np.array(Image.open(out1 / "depth.png"), dtype=np.int32)
        worst = int(np.max(np.abs(got - expected)))
        if worst > 0:
            fail(f"frame 1 ({' '.join(extra)}) depth off by up to {worst} mm")

    # Bad recordings: the error names the file.
    cut = work / "truncated.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 3])
    err = cairn_import(cairn, cut, work / "bad1", expect_ok=False)
    if "truncated.mcap" not in err:
        fail(f"truncated recording: error does not name the file: {err.strip()}")
    colour_only = work / "colour-only.mcap"
    write_recording(colour_only, depth_mm, rgb, camera, with_depth=False)
    err = cairn_import(cairn, colour_only, work / "bad2", expect_ok=False)
    if "colour-only.mcap" not in err or "no depth" not in err:
        fail(f"recording without depth: unclear error: {err.strip()}")

    print(
        f"mcap round trip: ok ({depth_mm.shape[1]} x {depth_mm.shape[0]}, "
        f"{len(doc['objects'])} objects, {recording.stat().st_size} bytes)"
    )


if __name__ == "__main__":
    main()
