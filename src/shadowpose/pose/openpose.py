"""The ``openpose`` backend: tf-pose-estimation's mobilenet_thin OpenPose model via cv2.dnn.

This is the model the paper's released code ran (COCO-18 heatmaps and PAFs from a
MobileNet-v1 trunk with "thin" refinement stages). The graph is fetched on first use
(:mod:`shadowpose.assets`); grouping into people is :mod:`shadowpose.pose.paf`.

Network input: the image resized, keeping its aspect ratio, to fit ``net_resolution``
(both sides rounded to multiples of 16), as raw BGR float 0..255. Output: (1, 57, h/8,
w/8) = 18 part heatmaps (COCO-18 order), background, 38 PAF channels. The maps are
upsampled ``upsample`` times before peak finding and limb scoring; keypoints are returned
in pixels of the input image.

Speed/accuracy: the cost of the network grows with the input area (on 2 CPU threads about
30 ms at 256x192, 50 ms at 256x256, 200 ms at 640x480); small people need a large input.
The released code used 432x368 — our default. Measured numbers: docs/benchmarks/pose.md (accuracy)
and docs/benchmarks/speed.md (latency).

Test-time augmentation (``scales``, ``flip``): the maps of the image at several input sizes
and of its mirror image (turned back by :func:`mirror_maps`) are averaged before grouping, as
OpenPose's own evaluation does (Cao et al., TPAMI 2019, §5: scale search; the flip as in
most bottom-up evaluations since). Each pass costs a network run (a scale s about s² of one).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from ..assets import OPENPOSE_MOBILENET_THIN, ensure_model
from ..checks import check_image
from .keypoints import FLIP_COCO18_INDEX, FLIP_LIMB_INDEX, LIMB_PAF_CHANNELS, NUM_COCO18, Person
from .paf import PafConfig, group_people

if TYPE_CHECKING:   # torch is imported where the torch engine or training needs it
    import torch

NET_STRIDE = 8
#: the network input's sides are multiples of this (the trunk's stride-2 layers pad as TensorFlow's SAME for even sizes)
NET_MULTIPLE = 16
DEFAULT_NET_RESOLUTION = (432, 368)
#: How the network runs (see :class:`OpenPoseEstimator`).
ENGINES = ("cv2", "torch", "onnx")
# Network-input pixel of stride-8 map cell 0's centre. Calibrated against COCO ground truth
# (benchmarks/pose/pose_accuracy.py --calibrate-offset): see docs/benchmarks/pose.md. Being the centre
# of the 8-pixel cell, it also makes a mirrored input's maps the mirror of the maps.
MAP_OFFSET = 3.5
#: The input scales test-time augmentation accepts (relative to ``net_resolution``).
SCALE_RANGE = (0.25, 4.0)


def _mirror_tables() -> tuple[list[int], np.ndarray]:
    """Source channel and sign of each of the 57 output channels for :func:`mirror_maps`."""
    source = [*FLIP_COCO18_INDEX, NUM_COCO18] + [0] * (2 * len(LIMB_PAF_CHANNELS))
    sign = np.ones(len(source), np.float32)
    for k, (cx, cy) in enumerate(LIMB_PAF_CHANNELS):
        jx, jy = LIMB_PAF_CHANNELS[FLIP_LIMB_INDEX[k]]
        source[NUM_COCO18 + 1 + cx], sign[NUM_COCO18 + 1 + cx] = NUM_COCO18 + 1 + jx, -1.0   # x mirrored
        source[NUM_COCO18 + 1 + cy] = NUM_COCO18 + 1 + jy
    return source, sign


_MIRROR_SOURCE, _MIRROR_SIGN = _mirror_tables()


def mirror_maps(maps: np.ndarray) -> np.ndarray:
    """Turn the network's maps of a mirrored image into maps of the image itself.

    Args:
        maps: (B, 57, h, w) float maps of horizontally mirrored inputs: 18 part heatmaps
            (COCO-18), background, 38 PAF channels (:data:`~shadowpose.pose.keypoints.LIMB_PAF_CHANNELS`).

    Returns:
        (B, 57, h, w): flipped back along the width, each left part's heatmap swapped with its
        right part's, each limb's PAF taken from its mirror limb with the x component negated.
    """
    if maps.ndim != 4 or maps.shape[1] != len(_MIRROR_SOURCE):
        raise ValueError(f"maps must have shape (B, {len(_MIRROR_SOURCE)}, h, w), got {maps.shape}")
    return maps[:, _MIRROR_SOURCE, :, ::-1] * _MIRROR_SIGN[None, :, None, None]


def mirror_maps_torch(maps: "torch.Tensor") -> "torch.Tensor":
    """:func:`mirror_maps` of a (B, 57, h, w) torch tensor (any device; no gradient needed)."""
    import torch

    if maps.ndim != 4 or maps.shape[1] != len(_MIRROR_SOURCE):
        raise ValueError(f"maps must have shape (B, {len(_MIRROR_SOURCE)}, h, w), got {tuple(maps.shape)}")
    sign = torch.as_tensor(_MIRROR_SIGN, dtype=maps.dtype, device=maps.device)[None, :, None, None]
    return maps[:, _MIRROR_SOURCE].flip(-1) * sign


def parse_resolution(spec: str | tuple[int, int]) -> tuple[int, int]:
    """Parse ``"WxH"`` (either may be -1: set from the image's aspect ratio)."""
    if isinstance(spec, tuple):
        w, h = spec
    else:
        try:
            w_s, h_s = str(spec).lower().split("x")
            w, h = int(w_s), int(h_s)
        except ValueError:
            raise ValueError(f"resolution must look like 432x368 or -1x368, got {spec!r}") from None
    if (w <= 0 and w != -1) or (h <= 0 and h != -1) or (w == -1 and h == -1):
        raise ValueError(f"resolution must have positive sides (one may be -1), got {w}x{h}")
    return int(w), int(h)


def format_resolution(resolution: tuple[int, int]) -> str:
    """(w, h) → ``"WxH"`` (the inverse of :func:`parse_resolution`)."""
    return f"{resolution[0]}x{resolution[1]}"


#: How the network box meets the image: ``"fixed"`` as given; ``"oriented"`` turned to the image's
#: orientation — a portrait frame gets a portrait box of the same pixels (issue 40: a 362x640
#: portrait frame fills 44 % of a landscape 256x192 box, its people 47–82 px tall; turned, the
#: default's KR went from 0.542 / 0.248 to 0.698 / 0.390 at 2 / 3 layers, at no cost).
BOXES = ("oriented", "fixed")


def oriented_box(image_wh: tuple[int, int], box: tuple[int, int]) -> tuple[int, int]:
    """``box`` (w, h) turned to the orientation of an image of size ``image_wh``: its sides swapped
    when one is landscape and the other portrait; a square image, a square box or a box with a
    -1 side stay as they are.

    >>> oriented_box((362, 640), (256, 192)), oriented_box((640, 480), (256, 192))
    ((192, 256), (256, 192))
    """
    (iw, ih), (bw, bh) = image_wh, box
    if min(bw, bh) <= 0 or iw == ih or bw == bh or (iw > ih) == (bw > bh):
        return box
    return bh, bw


def network_input_size(image_wh: tuple[int, int], net_resolution: tuple[int, int], multiple: int = NET_MULTIPLE,
                       box: str = "fixed") -> tuple[int, int]:
    """The (w, h) the network sees for an image of size ``image_wh``.

    The image keeps its aspect ratio: it is scaled to fit inside ``net_resolution`` (or to
    the given side when the other is -1; with ``box="oriented"`` the box first turned to the
    image's orientation, :func:`oriented_box`), then each side is rounded to a multiple of
    ``multiple`` (the residual stretch is under half a multiple per side).
    """
    if box not in BOXES:
        raise ValueError(f"box must be one of {', '.join(BOXES)}, got {box!r}")
    iw, ih = image_wh
    nw, nh = oriented_box(image_wh, net_resolution) if box == "oriented" else net_resolution
    if nw == -1:
        scale = nh / ih
    elif nh == -1:
        scale = nw / iw
    else:
        scale = min(nw / iw, nh / ih)
    w = max(multiple, int(round(iw * scale / multiple)) * multiple)
    h = max(multiple, int(round(ih * scale / multiple)) * multiple)
    return w, h


class OpenPoseEstimator:
    """Multi-person COCO-18 pose estimation with the mobilenet_thin OpenPose model.

    Args:
        net_resolution: (w, h) box the network input is fitted into, or "WxH" (-1 for
            one side keeps the aspect ratio); default 432x368 as in the paper's code.
        upsample: factor by which the network's stride-8 maps are enlarged before
            grouping (4, as tf-pose-estimation; 8 is full input resolution, slower).
        paf: grouping thresholds (default: those a pose weights file recommends in its
            ``grouping`` metadata — :meth:`PafConfig.from_metadata` — or an exported ``.onnx``
            file in its own, else PafConfig's; a built network carries none: pass them here).
        threads: OpenCV (and, with the torch engine, PyTorch) threads (None: leave as is).
        model_path: a graph file (default: fetched and cached on first use).
        engine: ``"cv2"`` (cv2.dnn, the default; the graph's own weights only), ``"torch"``
            (the PyTorch port of the same network, :mod:`shadowpose.pose.torch_openpose`: same
            maps within 1e-4; batches in :meth:`predict_batch`, a GPU with ``device="cuda"``)
            or ``"onnx"`` (the port exported to ONNX and run by ONNX Runtime: as fast as
            cv2.dnn on a CPU, and it runs trained weights).
        device: the torch engine's device.
        scales: test-time augmentation: input sizes (relative to ``net_resolution``) whose
            maps are averaged, e.g. ``(1.0, 1.5)``; default one pass at ``net_resolution``.
        flip: test-time augmentation: also run each scale's mirror image (twice the passes).
        box: ``"fixed"`` (the default: ``net_resolution`` as given, the paper's code's way) or
            ``"oriented"`` (turned to each image's orientation: :data:`BOXES`).
        weights: other weights than the graph's: a pose-network weights file
            (:func:`shadowpose.pose.torch_openpose.save_weights`, e.g. the film-adapted
            network), an exported ``.onnx`` file, or a built network (a ``MobilenetThin``).
            Runs with the torch or onnx engine (cv2 becomes torch).
        name: the estimator's name in reports (default ``openpose``).
        stages: run the network's first ``stages`` refinement stages only (None: all of them;
            :func:`~shadowpose.pose.torch_openpose.first_stages`) — with the torch or onnx engine
            (cv2 becomes torch); an exported ``.onnx`` file runs as it was exported. The cut is a
            frozen copy: a network still in training (``weights`` a module) is not followed.

    ``predict(rgb)`` takes an HxWx3 uint8 RGB array and returns a list of
    :class:`~shadowpose.pose.keypoints.Person`, most confident first. ``concurrent`` is True
    when ``predict`` may run in several threads at once (the onnx engine; the others take turns).
    """

    name = "openpose"

    def __init__(
        self,
        net_resolution: str | tuple[int, int] = DEFAULT_NET_RESOLUTION,
        upsample: int = 4,
        paf: PafConfig | None = None,
        threads: int | None = None,
        model_path: str | Path | None = None,
        engine: str = "cv2",
        device: str = "cpu",
        weights=None,
        name: str | None = None,
        scales: tuple[float, ...] = (1.0,),
        flip: bool = False,
        box: str = "fixed",
        stages: int | None = None,
    ) -> None:
        self.net_resolution = parse_resolution(net_resolution)
        if stages is not None and (isinstance(stages, bool) or not isinstance(stages, int) or stages < 1):
            raise ValueError(f"stages must be a positive number of refinement stages, got {stages!r}")
        self.stages = stages
        if box not in BOXES:
            raise ValueError(f"box must be one of {', '.join(BOXES)}, got {box!r}")
        self.box = box
        if upsample < 1 or upsample > NET_STRIDE:
            raise ValueError(f"upsample must be in 1..{NET_STRIDE}, got {upsample}")
        self.scales = tuple(float(x) for x in scales)
        lo, hi = SCALE_RANGE
        if not self.scales or not all(lo <= x <= hi for x in self.scales):
            raise ValueError(f"scales must be one or more numbers in {lo:g}..{hi:g}, got {list(scales)}")
        self.flip = bool(flip)
        self.upsample = int(upsample)
        if threads is not None:
            cv2.setNumThreads(int(threads))
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if (weights is not None or stages is not None) and engine == "cv2":
            engine = "torch"   # cv2.dnn runs only the graph's own weights, all its stages
        if weights is not None and str(weights).endswith(".onnx"):
            engine = "onnx"
        if name:
            self.name = name
        self.engine = engine
        self._torch = self._onnx = None
        meta: dict = {}   # a pose weights file's metadata: the grouping it recommends
        if engine == "onnx":
            self._onnx, self.model_path, meta = _onnx_network(weights, model_path, threads, stages)
        elif engine == "torch":
            import torch

            from .torch_openpose import MobilenetThin, load_weights

            if threads is not None:
                torch.set_num_threads(int(threads))
            self._device = torch.device(device)
            if isinstance(weights, torch.nn.Module):
                net, self.model_path = weights, None
                self._device = next(net.parameters()).device   # a network in training stays where it is
            elif weights is not None:
                self.model_path = Path(weights)
                net, meta = load_weights(weights)
            else:
                self.model_path = Path(model_path) if model_path else ensure_model(OPENPOSE_MOBILENET_THIN)
                net = MobilenetThin.from_graph(self.model_path)
            if stages is not None:
                net = first_stages_of(net, stages, self.model_path)
            self._torch = net.to(self._device)
        else:
            path = Path(model_path) if model_path else ensure_model(OPENPOSE_MOBILENET_THIN)
            self.model_path = path
            self._net = cv2.dnn.readNetFromTensorflow(str(path))
        self.paf = paf if paf is not None else PafConfig.from_metadata(meta.get("grouping"))
        # cv2.dnn.Net is not safe to call from several threads at once (nor a torch network in
        # training); an ONNX Runtime session is, and then several frames can run at once.
        self._lock = threading.Lock()
        self.concurrent = self._onnx is not None

    def _network_input(self, rgb: np.ndarray, scale: float = 1.0) -> tuple[np.ndarray, tuple[int, int]]:
        """(1, 3, h, w) BGR float32 0..255 blob of an RGB image at ``scale`` × ``net_resolution``,
        and its size (w, h)."""
        check_image(rgb)
        ih, iw = rgb.shape[:2]
        scaled = tuple(side if side == -1 else side * scale for side in self.net_resolution)
        nw, nh = network_input_size((iw, ih), scaled, box=self.box)
        interp = cv2.INTER_AREA if nw < iw else cv2.INTER_LINEAR
        bgr = cv2.resize(rgb, (nw, nh), interpolation=interp)[:, :, ::-1]
        return np.ascontiguousarray(bgr.astype(np.float32).transpose(2, 0, 1)[None]), (nw, nh)

    def _network_inputs(self, rgb: np.ndarray) -> tuple[list[np.ndarray], tuple[int, int]]:
        """The blobs of every scale, and the size (w, h) at ``net_resolution`` that the maps are averaged at."""
        base = network_input_size(rgb.shape[1::-1], self.net_resolution, box=self.box)
        return [self._network_input(rgb, x)[0] for x in self.scales], base

    def _forward(self, blob: np.ndarray) -> np.ndarray:
        """(B, 3, h, w) blob → (B, 57, h/8, w/8) maps."""
        if self._onnx is not None:
            return self._onnx(blob)
        if self._torch is not None:
            import torch

            with torch.no_grad(), self._lock:   # a network in training mode may be shared
                return self._torch(torch.from_numpy(blob).to(self._device)).cpu().numpy()
        with self._lock:
            self._net.setInput(blob)
            return self._net.forward()

    def _averaged_maps(self, blobs: list[np.ndarray], size: tuple[int, int]) -> np.ndarray:
        """(B, 57, h/8, w/8) maps at network input ``size`` (w, h): the mean over the blobs of
        every scale and, with ``flip``, of their mirror images (one blob: its maps as they are)."""
        mh, mw = size[1] // NET_STRIDE, size[0] // NET_STRIDE
        total = None
        for blob in blobs:
            maps = self._forward(blob)
            if self.flip:
                maps = 0.5 * (maps + mirror_maps(self._forward(np.ascontiguousarray(blob[..., ::-1]))))
            if maps.shape[2:] != (mh, mw):
                maps = np.stack([_resize_stack(m, mw, mh) for m in maps])
            total = maps if total is None else total + maps
        return total if len(blobs) == 1 else total / len(blobs)

    def infer_maps(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Run the network on an HxWx3 uint8 RGB image (every scale and mirror of the test-time augmentation).

        Returns:
            heatmaps (18, h/8, w/8), pafs (38, h/8, w/8) as float32, and the network input
            size (w, h) at ``net_resolution``.
        """
        blobs, size = self._network_inputs(rgb)
        out = self._averaged_maps(blobs, size)[0]
        return out[:NUM_COCO18], out[NUM_COCO18 + 1:], size

    def predict(self, rgb: np.ndarray) -> list[Person]:
        """Detect people in an HxWx3 uint8 RGB image; keypoints in its pixels."""
        heatmaps, pafs, size = self.infer_maps(rgb)
        return self.people_from_maps(heatmaps, pafs, size, rgb.shape[:2])

    def predict_batch(self, images: list[np.ndarray], batch_size: int = 8) -> list[list[Person]]:
        """:meth:`predict` on many images; the torch engine runs images of equal network
        input sizes together, ``batch_size`` at a time (cv2.dnn: one by one)."""
        inputs = [self._network_inputs(im) for im in images]
        results: list[list[Person] | None] = [None] * len(images)
        step = batch_size if self.engine != "cv2" else 1
        by_size: dict[tuple, list[int]] = {}
        for i, (blobs, size) in enumerate(inputs):
            by_size.setdefault((size, *(b.shape for b in blobs)), []).append(i)
        for key, idx in by_size.items():
            size = key[0]
            for k in range(0, len(idx), step):
                chunk = idx[k:k + step]
                blobs = [np.concatenate([inputs[i][0][s] for i in chunk]) for s in range(len(self.scales))]
                maps = self._averaged_maps(blobs, size)
                for i, m in zip(chunk, maps):
                    results[i] = self.people_from_maps(m[:NUM_COCO18], m[NUM_COCO18 + 1:], size, images[i].shape[:2])
        return results

    def people_from_maps(self, heatmaps: np.ndarray, pafs: np.ndarray, net_size: tuple[int, int],
                         image_hw: tuple[int, int]) -> list[Person]:
        """The people :meth:`infer_maps`'s maps hold, grouped with ``self.paf``, in pixels of an
        image of ``image_hw`` (h, w) — :meth:`predict` is ``people_from_maps(*infer_maps(rgb),
        rgb.shape[:2])``; kept apart so that many groupings of one image's maps cost one network run."""
        nw, nh = net_size
        ih, iw = image_hw
        u = self.upsample
        if u > 1:   # both stacks in one resize: the cost is mostly per call, not per channel
            mh, mw = heatmaps.shape[1] * u, heatmaps.shape[2] * u
            both = _resize_stack(np.concatenate([heatmaps, pafs]), mw, mh)
            heatmaps, pafs = both[:NUM_COCO18], both[NUM_COCO18:]
        people = []
        for kp, score in group_people(heatmaps, pafs, self.paf):
            present = kp[:, 2] > 0
            for axis, scale in ((0, iw / nw), (1, ih / nh)):
                m = (kp[present, axis] + 0.5) / u - 0.5          # upsampled → stride-8 map
                x_net = NET_STRIDE * m + MAP_OFFSET              # map → network-input pixels
                kp[present, axis] = (x_net + 0.5) * scale - 0.5  # network input → image
            kp[present, 2] = np.clip(kp[present, 2], 1e-3, 1.0)
            people.append(Person(kp, float(score)))
        return people

    __call__ = predict


def first_stages_of(net, stages: int, source):
    """:func:`~shadowpose.pose.torch_openpose.first_stages` of a network read from ``source`` (a
    path, or None for a built network): one with too few stages a ModelError naming the file."""
    from ..errors import ModelError
    from .torch_openpose import first_stages

    if stages > net.num_stages:
        raise ModelError(f"{source or 'the network'}: has {net.num_stages} refinement stages, "
                         f"fewer than the {stages} asked for")
    return first_stages(net, stages)


def _onnx_network(weights, model_path, threads, stages=None):
    """The ONNX Runtime network of ``weights`` (an .onnx file, a pose weights file or a built
    network; None: the graph's weights), cut to its first ``stages`` stages if given, the file it
    came from and the grouping metadata its weights recommend. A weights file or the graph is
    exported once per machine into the user cache (:func:`~shadowpose.pose.onnx_runtime.cached_export`:
    keyed by its checksum and the stages kept, weights, never images; PyTorch is imported only to
    export); a built network is exported to a temporary file, removed at exit."""
    from ..errors import ModelError
    from .onnx_runtime import OnnxNetwork, cached_export, temporary_export

    if weights is not None and str(weights).endswith(".onnx"):
        if stages is not None:
            raise ModelError(f"{weights}: an exported network runs as it was exported (its stages cannot be "
                             f"cut here): run it as openpose-film:FILE.onnx, or give its weights file (.safetensors)")
        network = OnnxNetwork(weights, threads)
        return network, Path(weights), network.metadata
    if weights is not None and not isinstance(weights, (str, Path)):   # a built network: nothing to key a cache by
        from .torch_openpose import export_onnx

        built = weights if stages is None else first_stages_of(weights, stages, None)
        return OnnxNetwork(temporary_export(lambda dest: export_onnx(built, dest)), threads), None, {}
    if weights is not None:
        source = Path(weights)

        def export(dest: Path) -> Path:
            from .torch_openpose import export_onnx, load_weights

            net, meta = load_weights(source)   # checks the file: a bad one is never cached
            if stages is not None:
                net = first_stages_of(net, stages, source)
            return export_onnx(net, dest, grouping=meta.get("grouping"))
    else:
        source = Path(model_path) if model_path else ensure_model(OPENPOSE_MOBILENET_THIN)

        def export(dest: Path) -> Path:
            from .torch_openpose import MobilenetThin, export_onnx

            net = MobilenetThin.from_graph(source)
            return export_onnx(net if stages is None else first_stages_of(net, stages, source), dest)
    if not source.is_file():
        raise ModelError(f"{source}: no such pose weights file")
    variant = "" if stages is None else f"s{stages}"
    network = OnnxNetwork(cached_export(source, export, variant), threads)
    return network, source, network.metadata


def _resize_stack(maps: np.ndarray, w: int, h: int) -> np.ndarray:
    """Bicubic resize of a (C, h0, w0) stack to (C, h, w) with half-pixel-centre alignment
    (a view of a channels-last array: OpenCV resizes up to 512 channels in one call laid out so)."""
    c = maps.shape[0]
    hwc = np.ascontiguousarray(maps.transpose(1, 2, 0))
    return cv2.resize(hwc, (w, h), interpolation=cv2.INTER_CUBIC).reshape(h, w, c).transpose(2, 0, 1)
