"""A PyTorch port of the ``openpose`` backend's network (tf-pose-estimation's mobilenet_thin).

The weights are read out of the same graph file the cv2.dnn backend runs
(:mod:`shadowpose.assets`): cv2.dnn parses the TensorFlow graph, folds batch norm into the
convolutions, and exposes every layer's blobs, which are copied here layer by layer. The
port gives (a) a differentiable pose network, for the pose-consistency loss of
:mod:`shadowpose.enhance.losses`, and (b) batched pose inference on a CPU or GPU. A test
checks that its maps equal cv2.dnn's on a real photo.

Architecture (the topology of tf-pose's ``network_mobilenet_thin.py``; widths, strides and
dilations from the graph):

- MobileNet-v1 trunk at width 0.75: ``Conv2d_0`` (3x3, stride 2, 24 ch) and eleven
  separable blocks ``Conv2d_1 … Conv2d_11`` (3x3 depthwise without activation, then 1x1
  pointwise + ReLU); strides 2 at blocks 2 and 4 (output stride 8); no dilation (block 6,
  stride 2 in MobileNet, has stride 1 here).
- ``feat_concat`` = [max-pool 2x2 of Conv2d_3, Conv2d_7, Conv2d_11] (96 + 384 + 384 = 864).
- Six refinement stages, each two branches (L1: 38 PAF channels, L2: 19 heatmap channels)
  of five separable convolutions; stage n > 1 takes [L1, L2 of stage n − 1, feat_concat] (the graph's order).
- Output [L2, L1] of stage 6: (B, 57, H/8, W/8) — 18 COCO-18 heatmaps, background, 38 PAFs.

Padding is TensorFlow's "SAME" (asymmetric at stride 2), so inputs should be multiples of
16 like the cv2.dnn backend's (:func:`shadowpose.pose.openpose.network_input_size`).
Input: BGR in 0..255 (``forward``) or RGB in [0, 1] (``forward_rgb``), as cv2.dnn receives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F

from .onnx_runtime import ONNX_GROUPING_KEY, check_grouping

#: (name, output channels, stride, dilation) of the trunk's separable blocks.
TRUNK = [(f"Conv2d_{i}", c, s, d) for i, (c, s, d) in enumerate(
    [(24, 2, 1), (48, 1, 1), (96, 2, 1), (96, 1, 1), (192, 2, 1), (192, 1, 1),
     (384, 1, 1), (384, 1, 1), (384, 1, 1), (384, 1, 1), (384, 1, 1), (384, 1, 1)])]
#: kernel sizes of the five separable convolutions of each stage branch
STAGE_KERNELS = [3, 3, 3, 1, 1]
NUM_STAGES = 6
HEATMAP_CHANNELS, PAF_CHANNELS = 19, 38


def pad_then_conv(x, weight, bias, stride, dilation, groups, pads) -> torch.Tensor:
    """Zero padding (F.pad order: left, right, top, bottom), then an unpadded convolution."""
    return F.conv2d(F.pad(x, pads), weight, bias, stride, 0, dilation, groups)


class _PaddedConv(torch.autograd.Function):
    """A convolution after zero padding (F.pad order: left, right, top, bottom), exported to ONNX
    as one ``Conv`` whose ``pads`` attribute holds the padding. The exporter's own translation of
    F.pad is a separate ``Pad`` node that ONNX Runtime neither fuses into the convolution nor runs
    in its blocked (NCHWc) layout: 30 ``Pad`` nodes and the layout changes around each took 28 %
    of the 2-stage network's time at 352x272 (docs/benchmarks/speed.md, "One Conv per layer")."""

    @staticmethod
    def forward(ctx, x, weight, bias, stride, dilation, groups, pads):
        return pad_then_conv(x, weight, bias, stride, dilation, groups, pads)

    @staticmethod
    def symbolic(g, x, weight, bias, stride, dilation, groups, pads):
        left, right, top, bottom = pads
        inputs = [x, weight] if bias is None else [x, weight, bias]
        return g.op("Conv", *inputs, strides_i=list(stride), dilations_i=list(dilation), group_i=groups,
                    pads_i=[top, left, bottom, right])


class SameConv(nn.Conv2d):
    """nn.Conv2d with TensorFlow "SAME" padding (extra row/column at the bottom/right)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pads = []
        for size, k, s, d in zip(x.shape[-2:][::-1], self.kernel_size[::-1], self.stride[::-1], self.dilation[::-1]):
            if s == 1 or int(size) % s == 0:
                # a size that is a multiple of the stride (every network input here): the padding
                # does not depend on the size, so an ONNX export keeps dynamic heights and widths
                total = max((k - 1) * d + 1 - s, 0)
            else:
                total = max((math.ceil(size / s) - 1) * s + (k - 1) * d + 1 - size, 0)
            pads += [total // 2, total - total // 2]
        if torch.onnx.is_in_onnx_export():
            return _PaddedConv.apply(x, self.weight, self.bias, self.stride, self.dilation, self.groups, tuple(pads))
        if pads[0] == pads[1] and pads[2] == pads[3]:   # symmetric: the convolution pads (no copy of x)
            return F.conv2d(x, self.weight, self.bias, self.stride, (pads[2], pads[0]), self.dilation, self.groups)
        return pad_then_conv(x, self.weight, self.bias, self.stride, self.dilation, self.groups, pads)


class Separable(nn.Module):
    """Depthwise kxk (no bias, no activation) then pointwise 1x1 with bias (+ ReLU)."""

    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1, relu: bool = True):
        super().__init__()
        self.depthwise = SameConv(cin, cin, k, stride, dilation=dilation, groups=cin, bias=False)
        self.pointwise = nn.Conv2d(cin, cout, 1)
        self.relu = relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.pointwise(self.depthwise(x))
        return F.relu(x) if self.relu else x


def frozen(model: nn.Module) -> nn.Module:
    """``model`` in eval mode with no parameter asking for gradients (a teacher, a loaded or
    mixed network); returned for chaining."""
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model


class MobilenetThin(nn.Module):
    """mobilenet_thin OpenPose: (B, 3, H, W) BGR 0..255 → (B, 57, H/8, W/8). See the module doc.

    Args:
        num_stages: refinement stages kept (1..6; the original has 6). A network with
            fewer stages outputs its last stage's maps: faster, for a student network.
    """

    def __init__(self, num_stages: int = NUM_STAGES) -> None:
        super().__init__()
        if not 1 <= int(num_stages) <= NUM_STAGES:
            raise ValueError(f"num_stages must be 1..{NUM_STAGES}, got {num_stages!r}")
        self.num_stages = int(num_stages)
        name0, c0, s0, _ = TRUNK[0]
        self.conv0 = SameConv(3, c0, 3, s0)
        self.trunk = nn.ModuleList()
        cin = c0
        for _, c, s, d in TRUNK[1:]:
            self.trunk.append(Separable(cin, c, 3, s, d))
            cin = c
        feat = TRUNK[3][1] + TRUNK[7][1] + TRUNK[11][1]
        self.stages = nn.ModuleList()
        for n in range(self.num_stages):
            cin = feat if n == 0 else feat + PAF_CHANNELS + HEATMAP_CHANNELS
            branches = nn.ModuleDict()
            for branch, cout in (("L1", PAF_CHANNELS), ("L2", HEATMAP_CHANNELS)):
                widths = [64, 64, 64, 256 if n == 0 else 64, cout]
                layers, c = [], cin
                for i, (k, w) in enumerate(zip(STAGE_KERNELS, widths)):
                    layers.append(Separable(c, w, k, relu=i < len(widths) - 1))
                    c = w
                branches[branch] = nn.Sequential(*layers)
            self.stages.append(branches)

    def features(self, bgr255: torch.Tensor) -> torch.Tensor:
        """The trunk's features every stage reads: (B, 3, H, W) BGR 0..255 → (B, 864, H/8, W/8)
        (three taps of the trunk, the first pooled to the others' stride)."""
        x = F.relu(self.conv0(bgr255))
        taps = {}
        for i, block in enumerate(self.trunk, start=1):
            x = block(x)
            if i in (3, 7, 11):
                taps[i] = x
        return torch.cat([F.max_pool2d(taps[3], 2, 2), taps[7], taps[11]], 1)

    def forward(self, bgr255: torch.Tensor, all_stages: bool = False) -> torch.Tensor | list[torch.Tensor]:
        """(B, 3, H, W) BGR in 0..255 (H, W multiples of 16) → (B, 57, H/8, W/8); with
        ``all_stages`` every stage's maps, first stage first (the intermediate supervision
        of OpenPose's training)."""
        feat = self.features(bgr255)
        x, outputs = feat, []
        for st in self.stages:
            l1, l2 = st["L1"](x), st["L2"](x)
            x = torch.cat([l1, l2, feat], 1)
            outputs.append(torch.cat([l2, l1], 1))
        return outputs if all_stages else outputs[-1]

    def forward_rgb(self, rgb01: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) RGB in [0, 1] → (B, 57, H/8, W/8), differentiable in the input."""
        return self.forward(rgb01.flip(1) * 255.0)

    @classmethod
    def from_graph(cls, path: str | Path | None = None, num_stages: int = NUM_STAGES) -> "MobilenetThin":
        """Build the port with the weights of the graph file (default: the fetched model);
        with ``num_stages`` < 6, the first stages' weights (frozen, eval mode)."""
        import cv2

        from ..assets import OPENPOSE_MOBILENET_THIN, ensure_model

        path = Path(path) if path else ensure_model(OPENPOSE_MOBILENET_THIN)
        net = cv2.dnn.readNetFromTensorflow(str(path))
        model = cls(num_stages)

        def blobs(name: str) -> list[torch.Tensor]:
            return [torch.from_numpy(b.copy()) for b in net.getLayer(name).blobs]

        def load_sep(mod: Separable, prefix: str) -> None:
            (dw,) = blobs(f"{prefix}_depthwise/depthwise")
            pw, bias = blobs(f"{prefix}_pointwise/Conv2D")
            _copy(mod.depthwise.weight, dw)
            _copy(mod.pointwise.weight, pw)
            _copy(mod.pointwise.bias, bias.reshape(-1))

        w, b = blobs("MobilenetV1/Conv2d_0/Conv2D")
        _copy(model.conv0.weight, w)
        _copy(model.conv0.bias, b.reshape(-1))
        for (name, *_), block in zip(TRUNK[1:], model.trunk):
            load_sep(block, f"MobilenetV1/{name}")
        for n, st in enumerate(model.stages, start=1):
            for branch in ("L1", "L2"):
                for i, layer in enumerate(st[branch], start=1):
                    load_sep(layer, f"Openpose/MConv_Stage{n}_{branch}_{i}")
        return frozen(model)


def interpolate_with_original(tuned: MobilenetThin, alpha: float) -> MobilenetThin:
    """The weight-space ensemble θ = (1 − α)·θ_original + α·θ_tuned (frozen, eval mode).

    WiSE-FT (Wortsman et al., "Robust fine-tuning of zero-shot models", CVPR 2022): mixing a
    fine-tuned network's weights with those it started from keeps much of the gain on the new
    distribution (the film) and much of the original's accuracy on the old one (the clear
    image). ``θ_original`` is the graph's, its first ``tuned.num_stages`` stages for a
    student with fewer. ``alpha`` in [0, 1]: 0 is the original, 1 the tuned network.
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    return weight_soup([tuned], [alpha])


def weight_soup(tuned: Sequence[MobilenetThin], alphas: Sequence[float]) -> MobilenetThin:
    """θ = (1 − Σα_i)·θ_original + Σ α_i·θ_i (frozen, eval mode): several networks fine-tuned
    from the same start, averaged in weight space with the original (a "model soup": Wortsman
    et al., ICML 2022; :func:`interpolate_with_original` is the one-network case).

    Args:
        tuned: networks with the same number of stages.
        alphas: one weight per network, each ≥ 0, summing to at most 1.
    """
    if not tuned or len(tuned) != len(alphas):
        raise ValueError(f"one weight per network: {len(tuned)} networks, {len(alphas)} weights")
    if any(a < 0 for a in alphas) or sum(alphas) > 1.0 + 1e-9:
        raise ValueError(f"the weights must be ≥ 0 and sum to at most 1, got {list(alphas)}")
    stages = {net.num_stages for net in tuned}
    if len(stages) > 1:
        raise ValueError(f"networks with different numbers of stages ({sorted(stages)}) do not mix")
    theta0 = MobilenetThin.from_graph(num_stages=tuned[0].num_stages).state_dict()
    rest = 1.0 - sum(alphas)
    mixed_state = {k: rest * v for k, v in theta0.items()}
    for net, alpha in zip(tuned, alphas):
        for k, v in net.state_dict().items():
            mixed_state[k] = mixed_state[k] + alpha * v.to(theta0[k])
    mixed = MobilenetThin(tuned[0].num_stages)
    mixed.load_state_dict(mixed_state)
    return frozen(mixed)


def _copy(param: torch.Tensor, value: torch.Tensor) -> None:
    if tuple(param.shape) != tuple(value.shape):
        raise ValueError(f"graph blob of shape {tuple(value.shape)} where the port expects {tuple(param.shape)}")
    with torch.no_grad():
        param.copy_(value)


def first_stages(model: MobilenetThin, stages: int) -> MobilenetThin:
    """``model`` stopped after its first ``stages`` refinement stages: a new network with a copy of
    the trunk's and those stages' weights (frozen, eval mode), whose output is stage ``stages``'s maps.

    Each of OpenPose's stages is trained to output the final maps (intermediate supervision), so a
    network cut short is a network, not a fragment: the shipped 6-stage film network's first 4 stages
    score within 0.01 KR of all 6 on covered video for 17 % fewer multiply-adds (docs/STREAM.md).

    Raises:
        ValueError: ``stages`` not in 1..``model.num_stages``.
    """
    if isinstance(stages, bool) or not isinstance(stages, int) or not 1 <= stages <= model.num_stages:
        raise ValueError(f"a network of {model.num_stages} stages keeps 1..{model.num_stages} of them, got {stages!r}")
    cut = MobilenetThin(stages)
    cut.load_state_dict({k: v for k, v in model.state_dict().items()
                         if not k.startswith("stages.") or int(k.split(".")[1]) < stages})
    return frozen(cut.to(next(model.parameters()).device))


#: ``format`` of a pose-network weights file's safetensors metadata.
WEIGHTS_FORMAT = "shadowpose-pose-1"
ARCH = "mobilenet-thin"


def save_weights(path: str | Path, model: MobilenetThin, half: bool = False, **provenance) -> Path:
    """Write the network's weights to ``path`` (safetensors, atomically), self-describing:
    ``arch``, ``num_stages`` and JSON provenance in the metadata. ``half`` stores float16
    (half the size; the maps move by under 1e-3)."""
    import json

    from safetensors.torch import save_file

    from ..io import atomic_path

    meta = {"format": WEIGHTS_FORMAT, "arch": ARCH, "num_stages": str(model.num_stages)}
    meta.update({k: json.dumps(v) for k, v in provenance.items()})
    dtype = torch.float16 if half else torch.float32
    state = {k: v.detach().to("cpu", dtype).contiguous() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        save_file(state, str(tmp), metadata=meta)
    return Path(path)


def load_weights(path: str | Path) -> tuple[MobilenetThin, dict]:
    """The network a pose weights file holds (float32, frozen, eval mode) and its metadata.

    Raises:
        ModelError: not a safetensors file, not a shadowpose pose network, or tensors that do
            not fit.
    """
    import json

    from safetensors import SafetensorError, safe_open

    from ..errors import ModelError

    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such pose weights file")
    try:
        with safe_open(str(p), framework="pt") as f:
            meta = dict(f.metadata() or {})
            state = {k: f.get_tensor(k).float() for k in f.keys()}
    except (SafetensorError, OSError, ValueError) as exc:
        raise ModelError(f"{p}: not a safetensors weights file ({str(exc).splitlines()[0]})") from None
    if meta.get("format") != WEIGHTS_FORMAT or meta.get("arch") != ARCH:
        what = meta.get("arch") or "no architecture"
        raise ModelError(f"{p}: not a shadowpose pose network (its metadata names {what!r}; expected {ARCH!r})")
    try:
        model = MobilenetThin(int(meta.get("num_stages", NUM_STAGES)))
        model.load_state_dict(state)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{p}: weights do not fit the {ARCH} network ({str(exc).splitlines()[0]})") from None
    info = {}
    for k, v in meta.items():
        try:
            info[k] = json.loads(v)
        except json.JSONDecodeError:
            info[k] = v
    check_grouping(p, info.get("grouping"))
    return frozen(model), info


def write_onnx_grouping(path: str | Path, grouping: dict) -> Path:
    """Record ``grouping`` (PafConfig fields, as a pose weights file's ``grouping`` metadata)
    in an ONNX file's metadata, in place — where :class:`OnnxNetwork` reads it, so an
    exported or quantised copy groups people as its weights file does."""
    import json

    import onnx

    from ..io import atomic_path

    check_grouping(Path(path), grouping)   # a file is never written with thresholds it would refuse
    model = onnx.load(str(path))
    props = {p.key: p.value for p in model.metadata_props}
    onnx.helper.set_model_props(model, {**props, ONNX_GROUPING_KEY: json.dumps(grouping)})
    with atomic_path(path) as tmp:   # a file that is there stays whole if this is interrupted
        onnx.save(model, str(tmp))
    return Path(path)


def export_onnx(model: MobilenetThin, path: str | Path, opset: int = 17, grouping: dict | None = None) -> Path:
    """Write the network as ONNX (atomically) with dynamic batch, height and width: input
    ``bgr`` (B, 3, H, W) BGR 0..255 with H, W multiples of 16, output ``maps`` (B, 57, H/8, W/8).
    ``grouping``: the thresholds its weights file recommends (its ``grouping`` metadata),
    recorded in the ONNX file's metadata (:func:`write_onnx_grouping`)."""
    import warnings

    from ..io import atomic_path

    if grouping:
        check_grouping(Path(path), grouping)   # before the export, so nothing is written
    model = model.eval()
    example = torch.zeros(1, 3, 192, 256)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the tracer's notes on the padding's Python arithmetic
        torch.onnx.export(model, example, str(tmp), input_names=["bgr"], output_names=["maps"], opset_version=opset,
                          dynamo=False, dynamic_axes={"bgr": {0: "batch", 2: "height", 3: "width"},
                                                      "maps": {0: "batch", 2: "map_height", 3: "map_width"}})
        if grouping:
            write_onnx_grouping(tmp, grouping)
    return Path(path)
