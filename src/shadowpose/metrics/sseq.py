"""SSEQ: Spatial-Spectral Entropy-based Quality, a no-reference image quality score.

Liu, Liu, Huang & Bovik, "No-reference image quality assessment based on spatial and
spectral entropies", Signal Processing: Image Communication 29(8):856–863, 2014. A port of
the LIVE MATLAB release (utlive/SSEQ), step by step:

1. grey = MATLAB ``rgb2gray`` (weights 0.2989/0.5870/0.1140, rounded to uint8);
2. 8x8 blocks, the border blocks zero-padded (MATLAB ``blkproc``);
3. spatial entropy of each block: −Σ p log2 p of its 256-bin histogram (``entropy``);
4. spectral entropy of each block: orthonormal 2-D DCT, DC set to 1e-8, squared
   coefficients normalised to sum 1, zeros set to 1e-8, −Σ p log2 p;
5. per map: the mean of the sorted values from index ceil(0.2n) to ceil(0.8n) (1-based,
   inclusive) and the biased skewness of all values;
6. three scales, halving with MATLAB's ``imresize(…, 0.5)`` (antialiased bicubic, uint8
   after each pass) → 12 features ``[mu_sp, ske_sp, mu_spec, ske_spec] × 3``;
7. features scaled by the model's fmin/fmax into [−1, 1]; a 5-class C-SVC gives class
   probabilities p_j, five nu-SVRs give scores q_j; SSEQ = 50 · Σ p_j q_j + 50.

Lower is better (0 best, 100 worst, as DMOS). The model file ``model.mat`` (trained on LIVE)
cannot ship with shadowpose: pass ``--sseq-model PATH`` or set ``SHADOWPOSE_SSEQ_MODEL``.
Get it from the LIVE SSEQ release (github.com/utlive/SSEQ, file model.mat; keep its
readme.txt copyright notice with any copy).
"""

from __future__ import annotations

import math
import os
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.fft import dctn
from scipy.stats import skew

from ..errors import InputError, ModelError

ENV_VAR = "SHADOWPOSE_SSEQ_MODEL"
WHERE_TO_GET = "the LIVE SSEQ release (github.com/utlive/SSEQ, file model.mat)"
BLOCK = 8
SCALES = 3


# ---------------------------------------------------------------- MATLAB building blocks

def rgb2gray_uint8(rgb: np.ndarray) -> np.ndarray:
    """MATLAB ``rgb2gray`` of a uint8 RGB image (uint8 out, rounded); grey passes through."""
    if rgb.ndim == 2:
        return rgb.astype(np.uint8)
    w = np.array([0.298936021293775, 0.587043074451121, 0.114020904255103])
    # MATLAB rounds halves away from zero (numpy's rint rounds them to even)
    return np.clip(np.floor(rgb[..., :3].astype(np.float64) @ w + 0.5), 0, 255).astype(np.uint8)


def _cubic(x: np.ndarray) -> np.ndarray:
    ax = np.abs(x)
    ax2, ax3 = ax * ax, ax * ax * ax
    return ((1.5 * ax3 - 2.5 * ax2 + 1) * (ax <= 1)
            + (-0.5 * ax3 + 2.5 * ax2 - 4 * ax + 2) * ((ax > 1) & (ax <= 2)))


def _contributions(in_len: int, out_len: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """MATLAB imresize's weights and (0-based) indices for one dimension, bicubic."""
    width = 4.0
    if scale < 1:  # antialiasing: stretch the kernel
        kernel = lambda x: scale * _cubic(scale * x)  # noqa: E731
        width = width / scale
    else:
        kernel = _cubic
    x = np.arange(1, out_len + 1, dtype=np.float64)
    u = x / scale + 0.5 * (1 - 1 / scale)
    left = np.floor(u - width / 2)
    p = int(math.ceil(width)) + 2
    idx = left[:, None] + np.arange(p)[None, :]
    weights = kernel(u[:, None] - idx)
    weights /= weights.sum(axis=1, keepdims=True)
    aux = np.concatenate([np.arange(1, in_len + 1), np.arange(in_len, 0, -1)])
    idx = aux[np.mod(idx - 1, len(aux)).astype(np.int64)] - 1
    keep = np.any(weights != 0, axis=0)
    return weights[:, keep], idx[:, keep]


def imresize_half_uint8(img: np.ndarray) -> np.ndarray:
    """MATLAB ``imresize(img, 0.5)`` of a uint8 grey image (bicubic, antialiased)."""
    out = img
    for axis in (0, 1):  # equal scales: MATLAB resizes the first dimension first
        in_len = out.shape[axis]
        out_len = int(math.ceil(in_len * 0.5))
        w, idx = _contributions(in_len, out_len, 0.5)
        a = np.moveaxis(out.astype(np.float64), axis, 0)
        res = np.einsum("ok,ok...->o...", w, a[idx])
        out = np.moveaxis(np.clip(np.floor(res + 0.5), 0, 255).astype(np.uint8), 0, axis)
    return out


def _blocks(img: np.ndarray) -> np.ndarray:
    """(n_blocks, 8, 8) blocks in column-major block order, zero-padded at the border."""
    h, w = img.shape
    ph, pw = -h % BLOCK, -w % BLOCK
    padded = np.pad(img, ((0, ph), (0, pw)))
    hb, wb = padded.shape[0] // BLOCK, padded.shape[1] // BLOCK
    b = padded.reshape(hb, BLOCK, wb, BLOCK).transpose(2, 0, 1, 3)  # (wb, hb, 8, 8): column-major
    return b.reshape(-1, BLOCK, BLOCK)


def spatial_entropy(blocks: np.ndarray) -> np.ndarray:
    """MATLAB ``entropy`` of each uint8 block (256-bin histogram, log2)."""
    n = blocks.shape[0]
    flat = blocks.reshape(n, -1).astype(np.int64)
    counts = np.zeros((n, 256), np.float64)
    np.add.at(counts, (np.repeat(np.arange(n), flat.shape[1]), flat.ravel()), 1.0)
    p = counts / flat.shape[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, p * np.log2(p), 0.0)
    return -terms.sum(axis=1)


def spectral_entropy(blocks: np.ndarray) -> np.ndarray:
    """The release's ``fecal`` on each block: entropy of the normalised DCT power."""
    rf = dctn(blocks.astype(np.float64), type=2, axes=(1, 2), norm="ortho")
    rf[:, 0, 0] = 1e-8
    power = rf**2
    nrf = power / power.sum(axis=(1, 2), keepdims=True)
    nrf[nrf == 0] = 1e-8
    return -(nrf * np.log2(nrf)).sum(axis=(1, 2))


def _pool(values: np.ndarray) -> tuple[float, float]:
    s = np.sort(values)
    n = len(s)
    lo, hi = math.ceil(n * 0.2), math.ceil(n * 0.8)   # 1-based, inclusive
    return float(s[lo - 1:hi].mean()), float(skew(s, bias=True))


def sseq_features(image: np.ndarray) -> np.ndarray:
    """The 12 SSEQ features of an HxWx3 uint8 RGB (or HxW uint8 grey) image."""
    grey = rgb2gray_uint8(np.asarray(image))
    feats: list[float] = []
    for _ in range(SCALES):
        b = _blocks(grey)
        feats += _pool(spatial_entropy(b))
        feats += _pool(spectral_entropy(b))
        grey = imresize_half_uint8(grey)
    return np.array(feats, np.float64)


# ---------------------------------------------------------------- the LIVE model

def resolve_model_path(path: str | os.PathLike | None = None) -> Path:
    """The SSEQ model file: ``path``, else ``$SHADOWPOSE_SSEQ_MODEL``.

    Raises:
        ModelError: neither is given, or the file does not exist.
    """
    chosen = path or os.environ.get(ENV_VAR)
    if not chosen:
        raise ModelError(f"SSEQ needs its model file: pass --sseq-model PATH or set {ENV_VAR}; "
                         f"get model.mat from {WHERE_TO_GET}")
    p = Path(chosen)
    if not p.is_file():
        raise ModelError(f"{p}: no such file (the SSEQ model.mat from {WHERE_TO_GET})")
    return p


def _fmt(v: float) -> str:
    return repr(float(v))


def _libsvm_text(m, svm_type: str) -> str:
    """A libsvm model file from the MATLAB struct that libsvm's MATLAB interface saves."""
    params = np.ravel(m["Parameters"])
    kernel = {0: "linear", 1: "polynomial", 2: "rbf", 3: "sigmoid"}[int(params[1])]
    nr_class = int(np.ravel(m["nr_class"])[0])
    total_sv = int(np.ravel(m["totalSV"])[0])
    lines = [f"svm_type {svm_type}", f"kernel_type {kernel}", f"gamma {_fmt(params[3])}",
             f"nr_class {nr_class}", f"total_sv {total_sv}",
             "rho " + " ".join(_fmt(v) for v in np.ravel(m["rho"]))]
    if np.size(m["Label"]):
        lines.append("label " + " ".join(str(int(v)) for v in np.ravel(m["Label"])))
    if np.size(m["ProbA"]):
        lines.append("probA " + " ".join(_fmt(v) for v in np.ravel(m["ProbA"])))
        lines.append("probB " + " ".join(_fmt(v) for v in np.ravel(m["ProbB"])))
    if np.size(m["nSV"]):
        lines.append("nr_sv " + " ".join(str(int(v)) for v in np.ravel(m["nSV"])))
    lines.append("SV")
    coef = np.atleast_2d(np.asarray(m["sv_coef"], np.float64))
    svs = m["SVs"]
    svs = svs.toarray() if hasattr(svs, "toarray") else np.asarray(svs)
    for i in range(total_sv):
        feats = " ".join(f"{j + 1}:{_fmt(v)}" for j, v in enumerate(svs[i]) if v != 0)
        lines.append(" ".join(_fmt(c) for c in coef[i]) + (" " + feats if feats else ""))
    return "\n".join(lines) + "\n"


class SseqModel:
    """The LIVE-trained SSEQ model (fmin, fmax, a C-SVC and five nu-SVRs) via libsvm."""

    def __init__(self, path: str | os.PathLike | None = None) -> None:
        import scipy.io

        from libsvm.svmutil import svm_load_model

        self.path = resolve_model_path(path)
        try:
            mat = scipy.io.loadmat(str(self.path), squeeze_me=False)
            self.fmin = np.ravel(mat["fmin"]).astype(np.float64)
            self.fmax = np.ravel(mat["fmax"]).astype(np.float64)
            svm = mat["svmmodel"][0, 0]
            svrs = [mat["svrmodel"][0, j][0, 0] for j in range(mat["svrmodel"].shape[1])]
        except Exception as exc:  # scipy raises several types for a wrong or corrupt file
            raise ModelError(f"{self.path}: not the SSEQ model.mat ({exc})") from None
        with tempfile.TemporaryDirectory(prefix="shadowpose-sseq-") as tmp:
            def load(text: str, name: str):
                f = Path(tmp) / name
                f.write_text(text)
                return svm_load_model(str(f))

            self.classifier = load(_libsvm_text(svm, "c_svc"), "svm.model")
            self.regressors = [load(_libsvm_text(r, "nu_svr"), f"svr{j}.model") for j, r in enumerate(svrs)]
        self.labels = list(self.classifier.get_labels())

    def scale(self, features: np.ndarray) -> np.ndarray:
        """Features → [−1, 1] by the model's fmin/fmax (the release's ``setscale``)."""
        return -1 + 2 * (features - self.fmin) / (self.fmax - self.fmin)

    def score_features(self, features: np.ndarray) -> float:
        """SSEQ score of a 12-feature vector."""
        from libsvm.svmutil import svm_predict

        x = [self.scale(np.asarray(features, np.float64)).tolist()]
        _, _, p = svm_predict([1], x, self.classifier, "-b 1 -q")
        q = [svm_predict([1], x, r, "-q")[0][0] for r in self.regressors]
        # p is in the classifier's label order, q in the order of the release's svrmodel{j}.
        return float(50.0 * np.dot(p[0], q) + 50.0)

    def score(self, image: np.ndarray) -> float:
        """SSEQ of an HxWx3 uint8 RGB (or grey) image: lower is better quality."""
        return self.score_features(sseq_features(image))


@lru_cache(maxsize=4)
def load_sseq_model(path: str | None = None) -> SseqModel:
    """The SSEQ model, loaded once per process per path."""
    return SseqModel(str(resolve_model_path(path)))


def sseq(image: np.ndarray, model_path: str | os.PathLike | None = None) -> float:
    """SSEQ score of an image (see the module docstring); lower is better."""
    if np.asarray(image).dtype != np.uint8:
        raise InputError("SSEQ takes a uint8 image")
    return load_sseq_model(str(model_path) if model_path else None).score(image)
