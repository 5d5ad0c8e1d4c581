"""The learned collapse predictor in Cairn (tract) beside onnxruntime, in one run.

    python scripts/bench_predict.py target/release/cairn [--rounds 3]

Both run assets/collapse-model.onnx on 128 x 128 inputs. Cairn's figures come from
`cairn bench predict --json` (a 10-object scene: every target's heatmap, the targets spread over
the cores, pre- and post-processing included; and the network alone, one map on one thread).
Cairn cuts the network in two when it loads it: the part that reads only the depth runs once per
scene, the rest once per target. onnxruntime runs the file as it is, one whole pass per map, with
2 intra-op threads and with 1; and, for the same work as Cairn, the two parts Cairn cut (written
by `cairn bench predict --export-split`): one scene part and ten target parts per scene. The
rounds alternate between the runtimes so that both see the same machine; medians are reported.
"""

import argparse
import concurrent.futures
import json
import os
import statistics
import subprocess
import tempfile
import time

import numpy as np
import onnxruntime as ort

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def session(path: str, threads: int, spin: bool = True) -> ort.InferenceSession:
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    if not spin:
        # Two sessions take turns here; a pool spinning after its run would steal the core the
        # other session needs.
        so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])


def median_ms(work, runs: int) -> float:
    for _ in range(10):
        work()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        work()
        times.append((time.perf_counter() - t) * 1000)
    return statistics.median(times)


def ort_ms(path: str, threads: int, inputs: dict, runs: int) -> float:
    s = session(path, threads)
    return median_ms(lambda: s.run(None, inputs), runs)


def ort_split_ms_per_map(parts: str, threads: int, inputs: dict, targets: int,
                         runs: int) -> float:
    """One scene part and `targets` target parts, per map: the work Cairn does for a scene."""
    scene = session(os.path.join(parts, "scene.onnx"), threads, spin=False)
    target = session(os.path.join(parts, "target.onnx"), threads, spin=False)
    links = [i.name for i in target.get_inputs()[1:]]

    def one_scene():
        features = scene.run(None, {"depth": inputs["depth"]})
        feed = {"target": inputs["target"], **dict(zip(links, features))}
        for _ in range(targets):
            target.run(None, feed)

    return median_ms(one_scene, max(runs // targets, 10)) / targets


def ort_split_parallel_ms_per_map(parts: str, inputs: dict, targets: int, runs: int) -> float:
    """Cairn's work as Cairn schedules it: the scene part once (2 threads), then the targets
    spread over 2 workers of one thread each (onnxruntime releases the GIL while it runs)."""
    scene = session(os.path.join(parts, "scene.onnx"), 2, spin=False)
    workers = [session(os.path.join(parts, "target.onnx"), 1) for _ in range(2)]
    links = [i.name for i in workers[0].get_inputs()[1:]]
    pool = concurrent.futures.ThreadPoolExecutor(2)

    def one_scene():
        features = scene.run(None, {"depth": inputs["depth"]})
        feed = {"target": inputs["target"], **dict(zip(links, features))}

        def share(k: int):
            for _ in range(k, targets, 2):
                workers[k].run(None, feed)

        list(pool.map(share, range(2)))

    return median_ms(one_scene, max(runs // targets, 10)) / targets


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("cairn")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--runs", type=int, default=100)
    args = p.parse_args()
    with open(os.path.join(ROOT, "assets", "collapse-model.json")) as f:
        card = json.load(f)
    model = os.path.join(ROOT, "assets", card["model"])
    size = card["input"]["size"]
    rng = np.random.default_rng(0)
    inputs = {
        "depth": rng.uniform(0.2, 0.8, (1, 1, size, size)).astype(np.float32),
        "target": (rng.random((1, 1, size, size)) < 0.05).astype(np.float32),
    }
    rows = {"cairn_ms_per_map": [], "cairn_ms_network": [], "cairn_ms_single_map": [],
            "cairn_ms_target_part": [], "ort2_ms": [], "ort1_ms": [],
            "ort2_split_ms_per_map": [], "ort2_split_parallel_ms_per_map": []}
    parts = tempfile.mkdtemp(prefix="cairn-split-")
    for _ in range(args.rounds):
        out = subprocess.run([args.cairn, "bench", "predict", "--json", "--runs", "30",
                              "--export-split", parts],
                             check=True, capture_output=True, text=True)
        c = json.loads(out.stdout)
        rows["cairn_ms_per_map"].append(c["ms_per_map"])
        rows["cairn_ms_network"].append(c["ms_network"])
        rows["cairn_ms_single_map"].append(c["ms_single_map"])
        rows["cairn_ms_target_part"].append(c["ms_network_target_part"])
        rows["ort2_ms"].append(ort_ms(model, 2, inputs, args.runs))
        rows["ort1_ms"].append(ort_ms(model, 1, inputs, args.runs))
        rows["ort2_split_ms_per_map"].append(
            ort_split_ms_per_map(parts, 2, inputs, c["objects"], args.runs))
        rows["ort2_split_parallel_ms_per_map"].append(
            ort_split_parallel_ms_per_map(parts, inputs, c["objects"], args.runs))
    m = {k: statistics.median(v) for k, v in rows.items()}
    print(f"onnxruntime {ort.__version__}, {args.rounds} rounds, medians (ms):")
    print(f"  Cairn, per heatmap in a 10-object scene (2 threads): {m['cairn_ms_per_map']:.2f}")
    print(f"  Cairn, one heatmap alone, with pre/post-processing: {m['cairn_ms_single_map']:.2f}")
    print(f"  Cairn, the network, one full pass (1 thread):        {m['cairn_ms_network']:.2f}")
    print(f"  Cairn, the network's target part (1 thread):         "
          f"{m['cairn_ms_target_part']:.2f}")
    print(f"  onnxruntime, the network whole (2 threads):          {m['ort2_ms']:.2f}")
    print(f"  onnxruntime, the network whole (1 thread):           {m['ort1_ms']:.2f}")
    print(f"  onnxruntime, Cairn's two parts, per map (2 threads): "
          f"{m['ort2_split_ms_per_map']:.2f}")
    print(f"  onnxruntime, the two parts, targets over 2 threads:  "
          f"{m['ort2_split_parallel_ms_per_map']:.2f}")
    print(f"  Cairn per map / onnxruntime whole, 2 threads: "
          f"{m['cairn_ms_per_map'] / m['ort2_ms']:.2f}x")
    print(f"  Cairn per map / onnxruntime on the same two parts, 2 threads: "
          f"{m['cairn_ms_per_map'] / m['ort2_split_ms_per_map']:.2f}x")
    best = min(m["ort2_ms"], m["ort2_split_ms_per_map"], m["ort2_split_parallel_ms_per_map"])
    print(f"  Cairn per map / onnxruntime's best per map above: "
          f"{m['cairn_ms_per_map'] / best:.2f}x")
    print(f"  network, one full pass, 1 thread each, tract / onnxruntime: "
          f"{m['cairn_ms_network'] / m['ort1_ms']:.2f}x")
    print(json.dumps({**m, "rounds": args.rounds}))


if __name__ == "__main__":
    main()
