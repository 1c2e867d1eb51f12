"""ONNX Runtime sessions for a shared CPU, and the exports cached by the weights' checksum."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from shadowpose.pose import shipped_weights
from shadowpose.pose.onnx_runtime import EXPORT_VERSION, OnnxNetwork, cached_export, export_cache_dir

import procs


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADOWPOSE_CACHE", str(tmp_path / "cache"))
    return export_cache_dir()


def _export_counting(calls):
    from shadowpose.pose.torch_openpose import export_onnx, load_weights

    def export(weights):
        def write(dest):
            calls.append(weights)
            net, meta = load_weights(weights)
            return export_onnx(net, dest, grouping=meta.get("grouping"))
        return write
    return export


def test_an_export_is_made_once_and_then_read_from_the_cache(cache):
    calls: list = []
    export = _export_counting(calls)
    weights = shipped_weights("openpose-film-fast")
    first = cached_export(weights, export(weights))
    second = cached_export(weights, export(weights))
    assert first == second and first.parent == cache and len(calls) == 1
    assert first.with_name(first.name + ".sha256").is_file()
    blob = np.zeros((1, 3, 192, 256), np.float32)
    assert OnnxNetwork(first)(blob).shape == (1, 57, 24, 32)


def test_changed_weights_are_exported_again_and_a_damaged_entry_is_rebuilt(cache, tmp_path):
    import shutil

    calls: list = []
    export = _export_counting(calls)
    weights = tmp_path / "w.safetensors"
    shutil.copy(shipped_weights("openpose-film-fast"), weights)
    entry = cached_export(weights, export(weights))
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2])           # a damaged entry (a full disk, a crash)
    assert cached_export(weights, export(weights)) == entry and entry.read_bytes() == good and len(calls) == 2
    shutil.copy(shipped_weights("openpose-film"), weights)   # other weights under the same name
    other = cached_export(weights, export(weights))
    assert other != entry and len(calls) == 3


def test_the_estimator_uses_the_cache_and_keeps_the_weights_grouping(cache):
    from shadowpose.pose import create_estimator

    est = create_estimator("openpose-film")
    assert est.engine == "onnx" and est.model_path == shipped_weights("openpose-film")
    assert est.paf.min_mean_score == pytest.approx(0.55)          # the soup's grouping, read from the export
    assert len(list(cache.glob("openpose-film-*.onnx"))) == 1


def test_sessions_never_spin_and_take_the_threads_asked_for(cache):
    from shadowpose.pose import create_estimator

    est = create_estimator("openpose-film-fast", threads=1)
    options = est._onnx.session.get_session_options()
    assert options.intra_op_num_threads == 1 and options.inter_op_num_threads == 1
    assert options.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    assert est.concurrent


def test_a_start_with_a_cached_export_imports_no_pytorch(tmp_path):
    """PyTorch's import is 1.7 s of a start: the parser and a pipeline on a cached export need none."""
    code = ("import sys\n"
            "from shadowpose.cli import build_parser\n"
            "build_parser().parse_args(['run', '--source', 'x.mp4'])\n"
            "from shadowpose.stream.pipeline import Pipeline\n"
            "Pipeline()\n"
            "print('torch' in sys.modules)\n")
    env = {**__import__("os").environ, "SHADOWPOSE_CACHE": str(tmp_path)}
    first = procs.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.strip() == "True"                         # the first start exports (PyTorch)
    again = procs.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert again.returncode == 0 and again.stdout.strip() == "False", again.stderr[-2000:]


def test_a_cache_that_cannot_be_written_exports_for_the_process_only(cache, monkeypatch):
    import shadowpose.pose.onnx_runtime as onnx_runtime

    def refuse(dest):
        raise PermissionError(13, "Permission denied", str(dest))

    monkeypatch.setattr(onnx_runtime, "atomic_path", refuse)   # a read-only cache folder
    calls: list = []
    weights = shipped_weights("openpose-film-fast")
    path = cached_export(weights, _export_counting(calls)(weights))
    assert path.is_file() and path.parent != cache and len(calls) == 1
    assert OnnxNetwork(path)(np.zeros((1, 3, 192, 256), np.float32)).shape == (1, 57, 24, 32)


def test_a_network_cut_to_its_first_stages_is_the_full_networks_stage_and_has_its_own_entry(cache, astronaut):
    import torch

    from shadowpose.errors import ModelError
    from shadowpose.pose import create_estimator
    from shadowpose.pose.torch_openpose import load_weights

    cut = create_estimator("openpose-film-4", net_resolution="256x192")
    assert cut.engine == "onnx" and cut.stages == 4 and cut.model_path == shipped_weights("openpose-film")
    assert cut.paf.min_mean_score == pytest.approx(0.55)   # the 6-stage file's grouping
    whole = create_estimator("openpose-film", net_resolution="256x192")
    assert len(list(cache.glob("openpose-film-*-s4-v*.onnx"))) == 1 and len(list(cache.glob("openpose-film-*.onnx"))) == 2
    blob, _ = cut._network_input(astronaut)
    net, _ = load_weights(shipped_weights("openpose-film"))
    with torch.no_grad():
        stage4 = net(torch.from_numpy(blob), all_stages=True)[3].numpy()
    np.testing.assert_allclose(cut._forward(blob), stage4, atol=2e-4)
    assert np.abs(whole._forward(blob) - stage4).max() > 1e-2   # the cut is another network's output
    torch_cut = create_estimator("openpose-film-4", net_resolution="256x192", engine="torch")
    np.testing.assert_allclose(torch_cut._forward(blob), stage4, atol=1e-5)
    with pytest.raises(ModelError, match=r"openpose-film-fast\.safetensors: has 2 refinement stages, fewer than the 4"):
        create_estimator(f"openpose-film-4:{shipped_weights('openpose-film-fast')}")
    assert not list(cache.glob("openpose-film-fast-*"))     # nothing cached for a file that does not fit
    with pytest.raises(ModelError, match=rf"s4-v{EXPORT_VERSION}\.onnx: an exported network runs as it was exported"):
        create_estimator(f"openpose-film-4:{next(cache.glob('openpose-film-*-s4-v*.onnx'))}")
