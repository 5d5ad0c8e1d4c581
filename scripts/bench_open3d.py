"""Cairn's point-cloud stages beside Open3D's, on the same clouds, in one run.

Usage: bench_open3d.py CAIRN [DEPTH.png] [--runs N]

Runs `cairn bench import --export-cloud --export-objects`, loads the clouds it wrote into Open3D
(PyPI `open3d`), times the same operations with the same parameters, and prints both with their
ratios:

- voxel down-sampling of the pass-through cloud (4 mm voxels),
- one RANSAC plane on that cloud (4 mm, up to 1000 hypotheses, stopping at the same
  confidence, 0.99999999),
- clustering the objects' voxels with a 9 mm neighbour distance: Euclidean clustering in Cairn,
  DBSCAN with min_points = 1 in Open3D, which is the same partition.

Both use every core of the machine (Cairn through rayon, Open3D through OpenMP). Exits non-zero
when Cairn is slower at any stage.
"""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import open3d as o3d


def median_ms(runs, f):
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        times.append((time.perf_counter() - t) * 1000.0)
    return statistics.median(times)


def main():
    args = sys.argv[1:]
    runs = 20
    if "--runs" in args:
        k = args.index("--runs")
        runs = int(args[k + 1])
        del args[k : k + 2]
    cairn = args[0]
    with tempfile.TemporaryDirectory() as tmp:
        cloud_path = Path(tmp) / "cloud.npy"
        objects_path = Path(tmp) / "objects.npy"
        command = [
            cairn, "bench", "import", "--json", "--runs", str(runs),
            "--export-cloud", str(cloud_path), "--export-objects", str(objects_path),
        ]
        if len(args) > 1:
            command += ["--input", args[1]]
        ours = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
        cloud = np.load(cloud_path).astype(np.float64)
        objects = np.load(objects_path).astype(np.float64)

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    obj = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(objects))
    voxel = ours["voxel"]["size_m"]
    ransac = ours["ransac"]
    tolerance = ours["cluster"]["tolerance_m"]
    theirs = {
        "voxel": median_ms(runs, lambda: pcd.voxel_down_sample(voxel)),
        "ransac": median_ms(
            runs,
            lambda: pcd.segment_plane(
                distance_threshold=ransac["distance_m"],
                ransac_n=3,
                num_iterations=ransac["iterations"],
                probability=0.99999999,
            ),
        ),
        "cluster": median_ms(runs, lambda: obj.cluster_dbscan(eps=tolerance, min_points=1)),
    }
    clusters_theirs = int(np.max(np.asarray(obj.cluster_dbscan(eps=tolerance, min_points=1)))) + 1

    print(f"{ours['width']} x {ours['height']} frame, {ours['cloud_points']} points after the "
          f"pass-through, {ours['cluster']['points']} object voxels; median of {runs} runs")
    print(f"Open3D {o3d.__version__}; Cairn with {ours['threads']} threads")
    print(f"{'stage':<22}{'Cairn ms':>10}{'Open3D ms':>11}{'Open3D / Cairn':>16}")
    slower = []
    for stage in ("voxel", "ransac", "cluster"):
        a, b = ours[stage]["ms"], theirs[stage]
        print(f"{stage:<22}{a:>10.2f}{b:>11.2f}{b / a:>15.1f}x")
        if a > b:
            slower.append(stage)
    print(f"{'whole import':<22}{ours['import_ms']:>10.1f}")
    print(f"(Open3D finds {clusters_theirs} clusters among the object voxels)")
    if slower:
        print(f"Cairn is slower at: {', '.join(slower)}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
