"""Reconstruction attacks on film images: what an adversary who has the recording can undo.

- :func:`wiener_attack`: a classical reconstruction attack by an adversary who has the
  film image and knows the simulator (white box) but not the sampled film: Wiener
  deconvolution in linear light with the film's expected point-spread function for the
  number of layers (each layer passes (1 − h)·t of the light unscattered and scatters h·t
  into a two-Gaussian lobe; the mean parameters of :data:`shadowpose.film.DEFAULT_RANGES`).
  The lobes are far wider than any detail, so the filter mostly restores contrast: it
  divides every non-zero spatial frequency by the ballistic share and keeps the mean
  brightness (the camera's auto-exposure targets the clear scene's).

Nothing here writes images; the audit (:mod:`.audit`) reports numbers.
"""

from __future__ import annotations

import math

import numpy as np

from ..film import DEFAULT_RANGES, FilmRanges
from ..film.forward import angle_to_pixels, decode, focal_pixels, linear_to_srgb
from ..registry import Registry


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
# pairs of the COCO train split (benchmarks/enhance/tune_wiener.py; never the test split).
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


class WienerAttack:
    """``wiener``: :func:`wiener_attack` with a fixed regulariser K (None: the tuned :data:`WIENER_K`)."""

    def __init__(self, noise_to_signal: float | None = None) -> None:
        self.noise_to_signal = noise_to_signal

    def attack(self, shadow: np.ndarray, layers: int) -> np.ndarray:
        return wiener_attack(shadow, layers, self.noise_to_signal)


class EnhancerAttack:
    """Any enhancer spec ``NAME[:WEIGHTS]`` as an attack (e.g. ``attacker``, the shipped
    network trained for fidelity): it sees the film image only."""

    def __init__(self, spec: str) -> None:
        from ..enhance import create_enhancer

        self.enhancer = create_enhancer(spec)

    def attack(self, shadow: np.ndarray, layers: int) -> np.ndarray:
        return self.enhancer.enhance(shadow)


#: The attacks that are not enhancers, by name: ``factory(wiener_k) -> attack``. Any other
#: name is an enhancer spec (:class:`EnhancerAttack`).
ATTACKS = Registry("attack")
ATTACKS.add("wiener", WienerAttack, "white-box Wiener deconvolution with the film's expected point-spread function")


def create_attack(spec: str, wiener_k: float | None = None):
    """An attack (``attack(shadow, layers) -> image``) by name, or by enhancer spec."""
    return ATTACKS.create(spec, wiener_k) if spec in ATTACKS else EnhancerAttack(spec)


def default_attacks() -> list[str]:
    """The attacks an audit runs unless told otherwise: the white-box Wiener deconvolution and,
    when its weights are installed, the shipped learned reconstruction attacker (``attacker``)."""
    from ..enhance import shipped_weights

    return ["wiener"] + (["attacker"] if shipped_weights("attacker") is not None else [])
