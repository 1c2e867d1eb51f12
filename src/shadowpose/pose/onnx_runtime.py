"""ONNX Runtime for the pose networks: sessions that share a busy CPU, exports cached by checksum.

Nothing here imports PyTorch: a network whose export is cached starts without it (the
``torch`` import alone costs about 1.7 s of a start on 2 cores).

Sessions (:func:`session_options`): ONNX Runtime's intra-op threads spin while they wait for
work by default. On an idle machine that saves a little; on a robot's shared CPU the spinning
threads take the cores from the processes (and from the pipeline's own decoding and grouping
threads) that the network waits for. The 2-stage film network at 256x192 on this project's
2-core machine, median ms per pass (`benchmarks/stream/engines_under_load.py`, docs/benchmarks/speed.md):
2 threads spinning 19.8 idle / 40.1 beside one CPU-bound process, not spinning 20.3 / 28.7;
1 thread 32–34 either way. So: all the threads asked for, never spinning, one inter-op thread.

Exports (:func:`cached_export`): a pose weights file (safetensors) is exported to ONNX once per
machine into the user cache (``$SHADOWPOSE_CACHE/onnx``), named by the SHA-256 of the weights
file, what is made of it (a network cut to its first stages) and :data:`EXPORT_VERSION`; a
changed weights file gets a new export, and an entry whose own checksum (kept beside it) does
not match is rebuilt, never trusted. Weights only: no image is ever written there.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from ..errors import ModelError
from ..io.files import atomic_path, sha256_of

#: The key of an exported ONNX file's metadata that holds its recommended grouping (JSON), as in a weights file.
ONNX_GROUPING_KEY = "grouping"
#: Bumped whenever the export changes (opset, graph, metadata): cached exports of another version are not used.
EXPORT_VERSION = 2


def onnx_available() -> bool:
    """Whether ONNX Runtime can be imported."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def session_options(threads: int | None = None):
    """ONNX Runtime session options for a CPU shared with other work (see the module docstring):
    ``threads`` intra-op threads (None: ONNX Runtime's choice, one per physical core), no spinning
    between operators or runs, one inter-op thread, operators run in order."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    if threads:
        options.intra_op_num_threads = int(threads)
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return options


def check_grouping(path: Path, grouping) -> None:
    """Raise ModelError naming ``path`` when the grouping a file recommends is not usable."""
    from .paf import PafConfig

    try:
        PafConfig.from_metadata(grouping)
    except ValueError as exc:
        raise ModelError(f"{path}: bad grouping metadata ({exc})") from None


class OnnxNetwork:
    """An exported pose network run by ONNX Runtime: ``(B, 3, H, W)`` BGR float32 → maps.
    ``metadata``: the ``grouping`` its file records (:func:`~shadowpose.pose.torch_openpose.write_onnx_grouping`),
    if any. ``threads``: intra-op threads (:func:`session_options`)."""

    def __init__(self, path: str | Path, threads: int | None = None) -> None:
        import onnxruntime as ort

        try:
            self.session = ort.InferenceSession(str(path), session_options(threads),
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:   # ONNX Runtime raises its own exception types for bad files
            raise ModelError(f"{path}: not an ONNX model ONNX Runtime can run ({str(exc).splitlines()[0]})") from None
        inputs = self.session.get_inputs()
        if [i.name for i in inputs] != ["bgr"] or len(inputs[0].shape) != 4:
            raise ModelError(f"{path}: not a shadowpose pose network (expects one input 'bgr' of 4 dimensions)")
        self.path = Path(path)
        self.metadata: dict = {}
        recorded = self.session.get_modelmeta().custom_metadata_map.get(ONNX_GROUPING_KEY)
        if recorded is not None:
            try:
                grouping = json.loads(recorded)
            except json.JSONDecodeError:
                raise ModelError(f"{path}: bad grouping metadata (not JSON: {recorded[:40]!r})") from None
            check_grouping(self.path, grouping)
            self.metadata[ONNX_GROUPING_KEY] = grouping

    def __call__(self, blob):
        return self.session.run(None, {"bgr": blob})[0]


def export_cache_dir() -> Path:
    """Where :func:`cached_export` keeps its files."""
    from ..assets import cache_dir

    return cache_dir() / "onnx"


def cached_export(weights: str | Path, export: Callable[[Path], Path], variant: str = "") -> Path:
    """The ONNX export of the network in the file ``weights``, from the cache or made now.

    Args:
        weights: the file the network comes from (a pose weights file, the OpenPose graph):
            its SHA-256 names the entry.
        export: writes the ONNX file to the path it is given (called only on a miss, with a
            temporary path that is renamed into the cache when it returns).
        variant: what ``export`` makes of the file beyond exporting it (e.g. ``"s4"``: its first
            4 stages), part of the entry's name; "" for the network as the file holds it.

    Returns:
        the cached ``.onnx`` file, whose checksum was checked against the one recorded beside it
        (where the cache cannot be written — read-only, full — a temporary export, removed at exit).
    """
    weights = Path(weights)
    tag = f"-{variant}" if variant else ""
    entry = export_cache_dir() / f"{weights.stem}-{sha256_of(weights)[:16]}{tag}-v{EXPORT_VERSION}.onnx"
    recorded = entry.with_name(entry.name + ".sha256")
    try:
        if recorded.read_text(encoding="ascii").strip() == sha256_of(entry):
            return entry
    except (OSError, UnicodeDecodeError):
        pass   # missing, unreadable or half-written: (re)built below
    try:
        with atomic_path(entry) as tmp:
            export(tmp)
        with atomic_path(recorded) as tmp:   # after the file: a checksum never vouches for another file
            tmp.write_text(sha256_of(entry) + "\n", encoding="ascii")
    except OSError:   # a read-only or full cache: export for this process only, as before there was a cache
        return temporary_export(export, entry.name)
    return entry


def temporary_export(export: Callable[[Path], Path], name: str = "pose.onnx") -> Path:
    """``export`` into a temporary folder of this process (weights, never images), removed at exit."""
    import atexit
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="shadowpose-pose-onnx-")
    atexit.register(shutil.rmtree, folder, True)
    return export(Path(folder) / name)
