"""int8 quantisation of the film-adapted pose network: speed and accuracy beside float32.

Usage:
    .venv/bin/python benchmarks/pose_int8.py [--pairs bench_out/pose_film/pairs_severity_1] [--out bench_out/int8]
        [--weights POSE.safetensors] [--modes dynamic static]

Exports a film-adapted pose network (the shipped `openpose-film` by default) to ONNX and
quantises it with ONNX Runtime: ``dynamic`` (weights int8, activations quantised on the fly)
and ``static`` (QDQ, weights int8 per channel, activations uint8 with ranges calibrated on
film images of train-split COCO photos at 256x192, 1–3 layers); times each on a 640x480 frame
at 256x192 and evaluates it on the 2-layer test pairs (KR against the original network on the
clear image). The project uses int8 only where KR stays within 0.01.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from shadowpose.demo import demo_image
from shadowpose.experiments.evaluate import EvalConfig, evaluate_pairs
from shadowpose.pose import SHIPPED, create_estimator
from shadowpose.pose.torch_openpose import export_onnx, load_weights


#: Mean absolute heatmap error (against float32) above which a quantised network is not evaluated.
MAX_MAP_ERROR = 0.01


def calibration_blobs(coco: Path, n: int = 48) -> list:
    """Network inputs (1, 3, 192, 256) of film images of train-split COCO photos, 1–3 layers."""
    from shadowpose.data import in_split
    from shadowpose.film import simulate
    from shadowpose.io import iter_image_paths, load_image
    from shadowpose.pose.formats import CocoGroundTruth

    gt = CocoGroundTruth(coco / "person_keypoints.json")
    photos = [p for p in iter_image_paths([coco / "images"]) if in_split(gt.image_id(p), "train")][:n]
    est = create_estimator("openpose-film", net_resolution="256x192")
    return [est._network_input(simulate(load_image(p), 1 + i % 3, rng=[7, i]))[0] for i, p in enumerate(photos)]


def quantize_static_film(fp32: Path, int8: Path, coco: Path) -> Path:
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.blobs = iter(calibration_blobs(coco))

        def get_next(self):
            blob = next(self.blobs, None)
            return None if blob is None else {"bgr": blob}

    quantize_static(str(fp32), str(int8), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
    return int8


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default="bench_out/pose_film/pairs_severity_1")
    ap.add_argument("--out", default="bench_out/int8")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--weights", default=None, help="pose weights (default: the shipped openpose-film)")
    ap.add_argument("--modes", nargs="+", default=["dynamic", "static"], choices=["dynamic", "static"])
    ap.add_argument("--calibration", default="../shared/data/coco_person", help="COCO folder (train split used)")
    args = ap.parse_args()
    from onnxruntime.quantization import QuantType, quantize_dynamic

    logging.getLogger().setLevel(logging.ERROR)   # the quantiser's notes on the padding's shape arithmetic
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    weights = args.weights or SHIPPED["openpose-film"].verified()
    stem = Path(weights).parent.name if args.weights else "openpose-film"
    fp32 = export_onnx(load_weights(weights)[0], out / f"{stem}.onnx")
    models = [("float32", fp32)]
    if "dynamic" in args.modes:
        models.append(("int8 (dynamic)", out / f"{stem}.int8-dynamic.onnx"))
        quantize_dynamic(str(fp32), str(models[-1][1]), weight_type=QuantType.QUInt8)
    if "static" in args.modes:
        models.append(("int8 (static, QDQ)", out / f"{stem}.int8-static.onnx"))
        quantize_static_film(fp32, models[-1][1], Path(args.calibration))
    frame = cv2.resize(demo_image(), (640, 480))
    print("| model | size MB | network at 256x192 (ms, median of 20) | heatmap error (mean abs, map max 1) | "
          "pixels above 0.1 | KR 2 layers | DR | SmAP |")
    print("|---|---|---|---|---|---|---|---|")
    reference = None
    for name, path in models:
        est = create_estimator(f"openpose-film:{path}", net_resolution="256x192", threads=args.threads)
        blob = est._network_input(frame)[0]
        for _ in range(3):
            est._forward(blob)
        times = []
        for _ in range(20):
            t = time.perf_counter()
            est._forward(blob)
            times.append((time.perf_counter() - t) * 1000)
        heat = est.infer_maps(frame)[0]
        reference = heat if reference is None else reference
        error = float(np.abs(heat - reference).mean())
        row = f"| {name} | {path.stat().st_size / 1e6:.1f} | {sorted(times)[10]:.1f} | {error:.4f} | {int((heat > 0.1).sum())} |"
        if error > MAX_MAP_ERROR:   # grouping noise maps takes minutes and says nothing more
            print(row + " maps wrong: not evaluated | | |", flush=True)
            continue
        cfg = EvalConfig(enhancer="none", backend=f"openpose-film:{path}", reference_backend="openpose", layers=[2])
        g = evaluate_pairs(args.pairs, out / f"eval-{path.stem}", cfg, progress=False)["by_layers"]["2"]
        print(row + f" {g['kr']:.3f} | {g['dr']:.3f} | {g['smap']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
