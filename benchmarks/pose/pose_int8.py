"""int8 quantisation of the film-adapted pose network: speed and accuracy beside float32.

Usage:
    .venv/bin/python benchmarks/pose/pose_int8.py [--pairs bench_out/pose_film/pairs_severity_1] [--out bench_out/int8]
        [--weights POSE.safetensors] [--modes dynamic static]

Exports a film-adapted pose network (the shipped `openpose-film` by default) to ONNX and
quantises it with ONNX Runtime: ``dynamic`` (weights int8, activations quantised on the fly)
and ``static`` (QDQ, weights int8 per channel, activations uint8 with ranges calibrated on
film images of train-split COCO photos at 256x192, 1–3 layers); times each on a 640x480 frame
at 256x192 and evaluates it on the 2-layer test pairs (KR against the original network on the
clear image). The project uses int8 only where KR stays within 0.01.

Two further static settings: ``static-equalized`` first rescales every separable layer's
depthwise channels against its pointwise columns (exact in float: no bias and no activation
between the two; the cross-layer equalisation of Nagel et al., "Data-Free Quantization
Through Weight Equalization and Bias Correction", ICCV 2019), and ``static-trunk`` quantises
only the MobileNet trunk. A diagnosis line gives the heatmap error of int8 weights alone
(per channel, activations float; simulated in PyTorch) by part of the network.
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
from shadowpose.pose.torch_openpose import export_onnx, load_weights, write_onnx_grouping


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


def equalize_separable(model):
    """A copy of ``model`` whose separable layers have depthwise channel c divided and pointwise
    input column c multiplied by s_c = sqrt(r1_c / r2_c) (r1, r2: the largest weight magnitude of
    each): the same function, with both weight ranges sqrt(r1_c r2_c) per channel."""
    import copy

    import torch

    from shadowpose.pose.torch_openpose import Separable

    model = copy.deepcopy(model)
    with torch.no_grad():
        for layer in model.modules():
            if isinstance(layer, Separable):
                dw, pw = layer.depthwise.weight, layer.pointwise.weight   # (C, 1, k, k), (O, C, 1, 1)
                r1 = dw.abs().flatten(1).amax(1)
                r2 = pw.abs()[:, :, 0, 0].amax(0)
                scale = torch.sqrt(r1 / r2.clamp(min=1e-12)).clamp(min=1e-6)
                dw.div_(scale.view(-1, 1, 1, 1))
                pw.mul_(scale.view(1, -1, 1, 1))
    return model


def weight_only_errors(model, blobs) -> dict:
    """Mean absolute heatmap error of int8 weights alone (symmetric, per output channel;
    activations float), quantising each part of the network in turn."""
    import copy

    import torch

    def quantised(pred):
        m = copy.deepcopy(model)
        with torch.no_grad():
            for name, conv in m.named_modules():
                if isinstance(conv, torch.nn.Conv2d) and pred(name):
                    w = conv.weight
                    step = (w.abs().flatten(1).amax(1).clamp(min=1e-12) / 127).view(-1, 1, 1, 1)
                    w.copy_((w / step).round().clamp(-127, 127) * step)
        return m

    parts = {"all": lambda n: True, "trunk": lambda n: not n.startswith("stages."),
             "first stage": lambda n: n.startswith("stages.0."),
             "refinement stages": lambda n: n.startswith("stages.") and not n.startswith("stages.0.")}
    x = [torch.from_numpy(b) for b in blobs]
    with torch.no_grad():
        ref = [model(b)[:, :19] for b in x]
        errors = {}
        for part, pred in parts.items():
            net = quantised(pred)
            errors[part] = float(np.mean([(net(b)[:, :19] - r).abs().mean().item() for b, r in zip(x, ref)]))
        return errors


def quantize_static_film(fp32: Path, int8: Path, coco: Path, trunk_only: bool = False) -> Path:
    import onnx
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.blobs = iter(calibration_blobs(coco))

        def get_next(self):
            blob = next(self.blobs, None)
            return None if blob is None else {"bgr": blob}

    extra = {}
    if trunk_only:   # the convolutions outside the stage branches (exported as /L1/…, /L2/…)
        extra["nodes_to_quantize"] = [n.name for n in onnx.load(str(fp32)).graph.node
                                      if n.op_type == "Conv" and not n.name.startswith(("/L1/", "/L2/"))]
    quantize_static(str(fp32), str(int8), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, **extra)
    return int8


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pairs", default="bench_out/pose_film/pairs_severity_1")
    ap.add_argument("--out", default="bench_out/int8")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--weights", default=None, help="pose weights (default: the shipped openpose-film)")
    ap.add_argument("--modes", nargs="+", default=["dynamic", "static"],
                    choices=["dynamic", "static", "static-equalized", "static-trunk"])
    ap.add_argument("--calibration", default="../shared/data/coco_person", help="COCO folder (train split used)")
    ap.add_argument("--busy", type=int, default=0,
                    help="CPU-bound neighbour processes while the networks are timed (default 0: idle)")
    args = ap.parse_args()
    from onnxruntime.quantization import QuantType, quantize_dynamic

    logging.getLogger().setLevel(logging.ERROR)   # the quantiser's notes on the padding's shape arithmetic
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    weights = args.weights or SHIPPED["openpose-film"].verified()
    stem = Path(weights).parent.name if args.weights else "openpose-film"
    model, meta = load_weights(weights)
    equalized_model = equalize_separable(model)
    grouping = meta.get("grouping")   # every copy groups people as the weights file does
    fp32 = export_onnx(model, out / f"{stem}.onnx", grouping=grouping)
    models = [("float32", fp32)]
    if "dynamic" in args.modes:
        models.append(("int8 (dynamic)", out / f"{stem}.int8-dynamic.onnx"))
        quantize_dynamic(str(fp32), str(models[-1][1]), weight_type=QuantType.QUInt8)
    if "static" in args.modes:
        models.append(("int8 (static, QDQ)", out / f"{stem}.int8-static.onnx"))
        quantize_static_film(fp32, models[-1][1], Path(args.calibration))
    if "static-equalized" in args.modes:
        equalized = export_onnx(equalized_model, out / f"{stem}.equalized.onnx", grouping=grouping)
        models.append(("int8 (static, equalized first)", out / f"{stem}.int8-static-equalized.onnx"))
        quantize_static_film(equalized, models[-1][1], Path(args.calibration))
    if "static-trunk" in args.modes:
        models.append(("int8 (static, trunk only)", out / f"{stem}.int8-static-trunk.onnx"))
        quantize_static_film(fp32, models[-1][1], Path(args.calibration), trunk_only=True)
    if grouping:
        for _, path in models[1:]:
            write_onnx_grouping(path, grouping)
    print(f"grouping: {grouping or 'the defaults'}")
    probe = calibration_blobs(Path(args.calibration), n=6)
    for label, net in (("as trained", model), ("equalized", equalized_model)):
        errors = weight_only_errors(net, probe)
        print(f"heatmap error of int8 weights alone ({label}): " + ", ".join(f"{k} {v:.4f}" for k, v in errors.items()))
    frame = cv2.resize(demo_image(), (640, 480))
    import subprocess

    neighbours = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    print(f"timed with {args.busy} CPU-bound neighbour process(es), {args.threads} threads")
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
        if not Path(args.pairs).is_dir():
            print(row + f" ({args.pairs} absent: not evaluated) | | |", flush=True)
            continue
        cfg = EvalConfig(enhancer="none", backend=f"openpose-film:{path}", reference_backend="openpose", layers=[2])
        g = evaluate_pairs(args.pairs, out / f"eval-{path.stem}", cfg, progress=False)["by_layers"]["2"]
        print(row + f" {g['kr']:.3f} | {g['dr']:.3f} | {g['smap']:.3f} |", flush=True)
    for p in neighbours:
        p.kill()
    return 0


if __name__ == "__main__":
    sys.exit(main())
