"""int8 quantisation of the film-adapted pose network: speed and accuracy beside float32.

Usage:
    .venv/bin/python benchmarks/pose_int8.py [--pairs bench_out/pose_film/pairs_severity_1] [--out bench_out/int8]

Exports the shipped `openpose-film` network to ONNX, quantises it with ONNX Runtime's dynamic
int8 quantisation (weights int8, activations quantised on the fly), times both on a 640x480
frame at 256x192, and evaluates both on the 2-layer test pairs (KR against the original
network on the clear image). The project uses int8 only where KR stays within 0.01.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import cv2

from shadowpose.demo import demo_image
from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.pose import SHIPPED, create_estimator
from shadowpose.pose.torch_openpose import export_onnx, load_weights


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default="bench_out/pose_film/pairs_severity_1")
    ap.add_argument("--out", default="bench_out/int8")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    from onnxruntime.quantization import QuantType, quantize_dynamic

    logging.getLogger().setLevel(logging.ERROR)   # the quantiser's notes on the padding's shape arithmetic
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fp32 = export_onnx(load_weights(SHIPPED["openpose-film"].verified())[0], out / "openpose-film.onnx")
    int8 = out / "openpose-film.int8.onnx"
    quantize_dynamic(str(fp32), str(int8), weight_type=QuantType.QUInt8)
    frame = cv2.resize(demo_image(), (640, 480))
    print("| model | size MB | predict at 256x192 (ms, median of 20) | KR 2 layers | DR | SmAP |")
    print("|---|---|---|---|---|---|")
    for name, path in (("float32", fp32), ("int8 (dynamic)", int8)):
        est = create_estimator(f"openpose-film:{path}", net_resolution="256x192", threads=args.threads)
        for _ in range(3):
            est.predict(frame)
        times = []
        for _ in range(20):
            t = time.perf_counter()
            est.predict(frame)
            times.append((time.perf_counter() - t) * 1000)
        cfg = EvalConfig(enhancer="none", backend=f"openpose-film:{path}", reference_backend="openpose", layers=[2])
        g = evaluate_pairs(args.pairs, out / f"eval-{path.stem}", cfg, progress=False)["by_layers"]["2"]
        print(f"| {name} | {path.stat().st_size / 1e6:.1f} | {sorted(times)[10]:.1f} | {g['kr']:.3f} | "
              f"{g['dr']:.3f} | {g['smap']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
