"""How much does the film hide, once the image is enhanced? Face detectability and attacks.

- :class:`FaceDetector`: MediaPipe's BlazeFace (full range, bundled in mediapipe 0.10.21).
  :func:`face_detection_rate` counts the clear image's faces that are found again in a
  film, enhanced or attacked image (IoU ≥ 0.3 with a clear face): the share of faces a
  face detector still finds — the first step of identifying someone.
- :func:`wiener_attack`: a classical reconstruction attack by an adversary who has the
  film image and knows the simulator (white box) but not the sampled film: Wiener
  deconvolution in linear light with the film's expected point-spread function for the
  number of layers (each layer passes (1 − h)·t of the light unscattered and scatters h·t
  into a two-Gaussian lobe; the mean parameters of :data:`shadowpose.film.DEFAULT_RANGES`).
  The lobes are far wider than any detail, so the filter mostly restores contrast: it
  divides every non-zero spatial frequency by the ballistic share and keeps the mean
  brightness (the camera's auto-exposure targets the clear scene's).

Nothing here writes images; the audit reports numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .film import DEFAULT_RANGES, FilmRanges
from .film.forward import angle_to_pixels, decode, focal_pixels, linear_to_srgb
from .tracking import box_iou


def _mid(r: tuple[float, float]) -> float:
    return 0.5 * (r[0] + r[1])


def film_otf(height: int, width: int, layers: int, ranges: FilmRanges = DEFAULT_RANGES) -> np.ndarray:
    """(H, W) optical transfer function of the expected film of ``layers`` layers,
    normalised to 1 at zero frequency (numpy FFT layout)."""
    fy = np.fft.fftfreq(height)[:, None]
    fx = np.fft.fftfreq(width)[None, :]
    f2 = fx**2 + fy**2
    focal = focal_pixels(width, _mid(ranges.hfov_deg))
    h = _mid(ranges.haze)   # the transmittance scales every frequency alike: it cancels
    sn = angle_to_pixels(_mid(ranges.near_lobe_deg), focal)
    sf = angle_to_pixels(_mid(ranges.far_lobe_deg), focal)
    sr = angle_to_pixels(_mid(ranges.roughness_deg), focal)
    wn = _mid(ranges.near_weight)
    gauss = lambda s: np.exp(-2.0 * math.pi**2 * s**2 * f2)  # noqa: E731  FT of a unit Gaussian
    layer = (1 - h) * gauss(sr) + h * (wn * gauss(sn) + (1 - wn) * gauss(sf))
    return layer**layers


# The Wiener regulariser K by number of layers, chosen for the highest mean PSNR on film
# pairs of the COCO train split (benchmarks/tune_wiener.py; never the test split).
WIENER_K: dict[int, float] = {1: 5e-2, 2: 3e-2, 3: 2e-2}


def wiener_attack(shadow: np.ndarray, layers: int, noise_to_signal: float | None = None,
                  ranges: FilmRanges = DEFAULT_RANGES) -> np.ndarray:
    """Reconstruct a clear image from an HxWx3 uint8 film image (see the module docstring).

    Args:
        layers: the number of layers the attacker assumes (1–3).
        noise_to_signal: the Wiener filter's regulariser K: X = conj(P)·I / (|P|² + K);
            None: the tuned :data:`WIENER_K` for ``layers``.
    """
    if noise_to_signal is None:
        noise_to_signal = WIENER_K[min(max(int(layers), 1), 3)]
    lin = decode(shadow).astype(np.float64)
    h, w = lin.shape[:2]
    pad = max(8, min(h, w) // 4)   # reflect padding against the FFT's wrap-around
    big = np.pad(lin, ((pad, pad), (pad, pad), (0, 0)), mode="reflect")
    otf = film_otf(big.shape[0], big.shape[1], layers, ranges)
    gain = otf / (otf**2 + noise_to_signal)
    gain[0, 0] = 1.0   # keep the mean brightness
    out = np.empty_like(big)
    for c in range(3):
        out[..., c] = np.real(np.fft.ifft2(np.fft.fft2(big[..., c]) * gain))
    out = np.clip(out[pad:pad + h, pad:pad + w], 0.0, 1.0)
    srgb = linear_to_srgb(out)
    return np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)


@dataclass
class Face:
    box: np.ndarray     # x0, y0, x1, y1 in pixels
    score: float


class FaceDetector:
    """MediaPipe face detection (BlazeFace full range, for faces up to about 5 m)."""

    def __init__(self, min_confidence: float = 0.5) -> None:
        from .pose.blazepose import _stderr_silenced

        with _stderr_silenced():
            import mediapipe as mp

            self._fd = mp.solutions.face_detection.FaceDetection(model_selection=1,
                                                                 min_detection_confidence=min_confidence)
            # warm up on a photo with a face: the graph initialises (and logs) on its first face
            from .demo import demo_image

            self._fd.process(np.ascontiguousarray(demo_image()))

    def detect(self, rgb: np.ndarray) -> list[Face]:
        """Faces in an HxWx3 uint8 RGB image."""
        h, w = rgb.shape[:2]
        res = self._fd.process(np.ascontiguousarray(rgb))
        faces = []
        for d in res.detections or []:
            b = d.location_data.relative_bounding_box
            box = np.array([b.xmin * w, b.ymin * h, (b.xmin + b.width) * w, (b.ymin + b.height) * h])
            faces.append(Face(box, float(d.score[0])))
        return faces

    def close(self) -> None:
        self._fd.close()


def matched_faces(clear: list[Face], test: list[Face], min_iou: float = 0.3) -> int:
    """How many clear faces have a test face with IoU ≥ ``min_iou`` (each used once)."""
    used, n = set(), 0
    for c in sorted(clear, key=lambda f: -f.score):
        best, best_j = 0.0, None
        for j, t in enumerate(test):
            if j not in used and (iou := box_iou(c.box, t.box)) > best:
                best, best_j = iou, j
        if best_j is not None and best >= min_iou:
            used.add(best_j)
            n += 1
    return n


def face_detection_rate(detector: FaceDetector, pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[int, int]:
    """(faces in the clear images, of them found again in the test images) over
    (clear, test) image pairs."""
    n_clear = n_found = 0
    for clear, test in pairs:
        c = detector.detect(clear)
        n_clear += len(c)
        if c:
            n_found += matched_faces(c, detector.detect(test))
    return n_clear, n_found
