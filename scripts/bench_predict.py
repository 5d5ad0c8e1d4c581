"""The learned collapse predictor in Cairn (tract) beside onnxruntime, in one run.

    python scripts/bench_predict.py target/release/cairn [--rounds 3]

Both run assets/collapse-model.onnx on one 128 x 128 input. Cairn's figures come from
`cairn bench predict --json` (a 10-object scene: every target's heatmap, the targets spread over
the cores, pre- and post-processing included; and the network alone, one map on one thread);
onnxruntime's from the same model with 2 intra-op threads and with 1, network only. The rounds
alternate between the two so that both see the same machine; medians are reported.
"""

import argparse
import json
import os
import statistics
import subprocess
import time

import numpy as np
import onnxruntime as ort

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ort_ms(path: str, threads: int, inputs: dict, runs: int) -> float:
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    session = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
    for _ in range(10):
        session.run(None, inputs)
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        session.run(None, inputs)
        times.append((time.perf_counter() - t) * 1000)
    return statistics.median(times)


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
            "ort2_ms": [], "ort1_ms": []}
    for _ in range(args.rounds):
        out = subprocess.run([args.cairn, "bench", "predict", "--json", "--runs", "30"],
                             check=True, capture_output=True, text=True)
        c = json.loads(out.stdout)
        rows["cairn_ms_per_map"].append(c["ms_per_map"])
        rows["cairn_ms_network"].append(c["ms_network"])
        rows["cairn_ms_single_map"].append(c["ms_single_map"])
        rows["ort2_ms"].append(ort_ms(model, 2, inputs, args.runs))
        rows["ort1_ms"].append(ort_ms(model, 1, inputs, args.runs))
    m = {k: statistics.median(v) for k, v in rows.items()}
    print(f"onnxruntime {ort.__version__}, {args.rounds} rounds, medians (ms):")
    print(f"  Cairn, per heatmap in a 10-object scene (2 threads): {m['cairn_ms_per_map']:.2f}")
    print(f"  Cairn, one heatmap alone, with pre/post-processing: {m['cairn_ms_single_map']:.2f}")
    print(f"  Cairn, the network alone (1 thread):                 {m['cairn_ms_network']:.2f}")
    print(f"  onnxruntime, the network (2 threads):                {m['ort2_ms']:.2f}")
    print(f"  onnxruntime, the network (1 thread):                 {m['ort1_ms']:.2f}")
    print(f"  Cairn per map / onnxruntime 2 threads: {m['cairn_ms_per_map'] / m['ort2_ms']:.2f}x")
    print(f"  network, 1 thread each, tract / onnxruntime: "
          f"{m['cairn_ms_network'] / m['ort1_ms']:.2f}x")
    print(json.dumps({**m, "rounds": args.rounds}))


if __name__ == "__main__":
    main()
