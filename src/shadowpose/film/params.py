"""Physical parameters of the film model, their ranges, and their random sampling.

Every parameter has a physical meaning and a range; :func:`sample_params` draws one film
(a stack of layers plus the camera behind it) uniformly within the ranges — domain
randomisation, so that a network trained on simulated film meets a real film within what
it has seen. The ranges at :data:`DEFAULT_RANGES` are the frozen default severity,
versioned by :data:`FILM_VERSION`; change either only together with a version bump.

Sources of the numbers (see docs/FILM.md):
- haze of LDPE film (ASTM D1003: the share of transmitted light deviated by more than
  2.5°): 23.6 % at 40 µm and 28.1 % at 60 µm (J Food Sci Technol 52(9):5456, 2015);
  freezer bags are often thicker and hazier, hence 15–40 % per layer;
- stacked layers: 1 − H_total = Π(1 − h_i) (J. Polym. Eng., doi 10.1515/polyeng-2019-0348);
  this holds by construction here, since each layer passes on an unscattered (1 − h) share;
- total luminous transmittance of clear PE film: about 0.86–0.92 per layer.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import cv2
import numpy as np

#: Version of the film model and its default ranges. Training runs and evaluations record it.
FILM_VERSION = "1.0"
MAX_LAYERS = 3


@dataclass(frozen=True)
class FilmRanges:
    """Ranges (low, high) of the film and camera parameters; each is sampled uniformly.

    Per layer of film:
        haze: share of the transmitted light that is scattered into the wide lobe (ASTM
            D1003 haze, > 2.5°). LDPE 40–60 µm: 0.24–0.28; freezer bags up to ~0.40.
        transmittance: total luminous transmittance (ballistic + scattered) of one layer.
        roughness_deg: σ (degrees) of the small-angle blur of the unscattered light, from
            surface micro-roughness (0.05° ≈ 0.4 px for a 640 px, 65° webcam).
        near_lobe_deg, far_lobe_deg: σ (degrees) of the two Gaussians whose mixture is the
            scattering lobe: a near part and a wide glow. With these ranges ≥ 75 % of the
            scattered light leaves the 2.5° cone, as the haze definition requires.
        near_weight: share of the near part in the lobe.
        stray_light: room light that reaches the film from outside the field of view,
            relative to the scene's mean (linear) luminance, times the share of it the
            scattering lobe sends into the lens. A layer adds a veil of haze × stray_light
            (so hazier film catches more stray light); the veils add up over the layers.
        wrinkle_haze: relative variation of the haze over the film (wrinkles, stretch).
        wrinkle_transmission: relative variation of the transmittance over the film.
    Per film (all layers) and camera:
        wrinkle_scale: size of the wrinkle pattern, as a share of the image's longer side.
        veil_gradient: the veil is brighter toward the light: (max − min)/(2·mean) across
            the image, in a random direction.
        veil_tint: ± deviation of the veil's red and blue from neutral (warm/cool light).
        hfov_deg: the camera's horizontal field of view (maps angles to pixels).
        exposure: auto-exposure's target, relative to the clear image's mean brightness.
        shot_noise: variance per unit linear signal (photon noise; full scale = 1).
        read_noise: σ of the signal-independent sensor noise (linear, full scale = 1).
        gamma: exponent applied after the sRGB curve (cameras' tone curves differ).
        jpeg_quality: JPEG quality when the camera compresses (with ``jpeg_probability``).
    """

    haze: tuple[float, float] = (0.15, 0.40)
    transmittance: tuple[float, float] = (0.86, 0.92)
    roughness_deg: tuple[float, float] = (0.03, 0.12)
    near_lobe_deg: tuple[float, float] = (4.0, 8.0)
    far_lobe_deg: tuple[float, float] = (10.0, 25.0)
    near_weight: tuple[float, float] = (0.4, 0.8)
    stray_light: tuple[float, float] = (0.05, 0.30)
    wrinkle_haze: tuple[float, float] = (0.0, 0.35)
    wrinkle_transmission: tuple[float, float] = (0.0, 0.04)
    wrinkle_scale: tuple[float, float] = (0.08, 0.25)
    veil_gradient: tuple[float, float] = (0.0, 0.7)
    veil_tint: tuple[float, float] = (-0.06, 0.06)
    hfov_deg: tuple[float, float] = (55.0, 78.0)
    exposure: tuple[float, float] = (0.85, 1.15)
    shot_noise: tuple[float, float] = (2e-4, 2e-3)
    read_noise: tuple[float, float] = (1e-3, 6e-3)
    gamma: tuple[float, float] = (0.9, 1.1)
    jpeg_quality: tuple[float, float] = (70, 95)
    jpeg_probability: float = 0.85
    #: the severity scale these ranges were made with (:func:`severity_ranges`; 1 = default)
    severity: float = 1.0


DEFAULT_RANGES = FilmRanges()

#: Version of the severity scale's formulas (:func:`severity_ranges`); recorded with them.
SEVERITY_VERSION = "1"
#: Haze per layer never exceeds this, whatever the severity (beyond it no image survives).
MAX_HAZE = 0.75


#: The heaviest film of the severity scale (severities are in (0, MAX_SEVERITY]).
MAX_SEVERITY = 4.0


def severity_ranges(severity: float, base: FilmRanges = DEFAULT_RANGES) -> FilmRanges:
    """The film ranges at a severity scale: 1 is ``base``, above 1 heavier film, below lighter.

    The real film's strength is unknown (bags differ, and so do rooms), so a network meant
    for real film is trained across a span of severities. Scale ``s`` multiplies what makes
    the film worse — each layer's haze (capped at :data:`MAX_HAZE`), its absorbed share
    1 − transmittance, the stray-light veil, shot and read noise — lowers the darker end of
    the auto-exposure by √s, and lowers the worst JPEG quality by 20 per unit of ``s`` above
    1 (at least 30). Formulas versioned by :data:`SEVERITY_VERSION`.

    >>> severity_ranges(1.0) == DEFAULT_RANGES
    True
    >>> severity_ranges(2.0).haze
    (0.3, 0.75)
    """
    s = float(severity)
    if not (math.isfinite(s) and 0 < s <= MAX_SEVERITY):
        raise ValueError(f"film severity must be in (0, {MAX_SEVERITY:g}], got {severity!r}")
    if s == 1.0:
        return replace(base, severity=1.0)

    def times(r: tuple[float, float], cap: float = math.inf) -> tuple[float, float]:
        return (min(cap, r[0] * s), min(cap, r[1] * s))

    lo_q = base.jpeg_quality[0] - 20 * max(0.0, s - 1)
    return replace(
        base,
        haze=times(base.haze, MAX_HAZE),
        transmittance=(1 - (1 - base.transmittance[0]) * s, 1 - (1 - base.transmittance[1]) * s),
        stray_light=times(base.stray_light),
        shot_noise=times(base.shot_noise),
        read_noise=times(base.read_noise),
        # lighter film (s < 1) raises the darker end, never past the brighter one
        exposure=(min(base.exposure[0] / math.sqrt(s), base.exposure[1]), base.exposure[1]),
        jpeg_quality=(max(30.0, lo_q), base.jpeg_quality[1]),
        severity=s,
    )


@dataclass(frozen=True)
class LayerParams:
    """One sampled layer (meanings as in :class:`FilmRanges`)."""

    haze: float
    transmittance: float
    roughness_deg: float
    near_lobe_deg: float
    far_lobe_deg: float
    near_weight: float
    stray_light: float
    wrinkle_haze: float
    wrinkle_transmission: float

    @property
    def veil(self) -> float:
        """Strength of this layer's veil, relative to the scene's mean luminance."""
        return self.haze * self.stray_light


@dataclass(frozen=True)
class FilmParams:
    """A sampled film: its layers (outermost first) and the camera behind it.

    ``jpeg_quality`` is 0 when the camera does not compress. ``veil_direction`` is the
    angle (radians, image x toward y) in which the veil brightens.
    """

    layers: tuple[LayerParams, ...]
    wrinkle_scale: float
    veil_gradient: float
    veil_direction: float
    veil_tint: tuple[float, float]
    hfov_deg: float
    exposure: float
    shot_noise: float
    read_noise: float
    gamma: float
    jpeg_quality: int
    version: str = FILM_VERSION
    severity: float = 1.0

    @property
    def n_layers(self) -> int:
        return len(self.layers)

    def with_layers(self, n: int) -> "FilmParams":
        """The same film with only its first ``n`` layers (the camera unchanged)."""
        if not 0 <= n <= len(self.layers):
            raise ValueError(f"this film has {len(self.layers)} layers, asked for {n}")
        return replace(self, layers=self.layers[:n])

    def ballistic_fraction(self) -> float:
        """Share of the light that no layer scattered: Π(1 − h_i)."""
        return float(np.prod([1.0 - l.haze for l in self.layers])) if self.layers else 1.0

    def to_row(self) -> dict[str, float | int | str]:
        """Flat dict for meta.csv: camera fields, then ``<field>_<k>`` per layer k (1-based)."""
        row: dict[str, float | int | str] = {"film_version": self.version, "severity": self.severity,
                                             "n_layers": self.n_layers}
        for f in fields(self):
            if f.name in ("layers", "version", "severity"):
                continue
            v = getattr(self, f.name)
            if f.name == "veil_tint":
                row["veil_tint_r"], row["veil_tint_b"] = round(v[0], 5), round(v[1], 5)
            else:
                row[f.name] = round(v, 6) if isinstance(v, float) else v
        row["ballistic_fraction"] = round(self.ballistic_fraction(), 5)
        for k, layer in enumerate(self.layers, 1):
            for name, v in asdict(layer).items():
                row[f"{name}_{k}"] = round(v, 6)
        return row


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def sample_params(rng: np.random.Generator, layers: int = MAX_LAYERS, ranges: FilmRanges = DEFAULT_RANGES) -> FilmParams:
    """Draw a film of ``layers`` layers and a camera, uniformly within ``ranges``.

    The draws are made in a fixed order for :data:`MAX_LAYERS` layers whatever ``layers``
    is, so ``sample_params(rng_seeded_s, 1)`` is ``sample_params(rng_seeded_s, 3)`` with
    two layers removed: adding layers to a film keeps the ones already there.
    """
    if not 0 <= layers <= MAX_LAYERS:
        raise ValueError(f"layers must be 0..{MAX_LAYERS}, got {layers}")
    stack = tuple(
        LayerParams(
            haze=_u(rng, ranges.haze),
            transmittance=_u(rng, ranges.transmittance),
            roughness_deg=_u(rng, ranges.roughness_deg),
            near_lobe_deg=_u(rng, ranges.near_lobe_deg),
            far_lobe_deg=_u(rng, ranges.far_lobe_deg),
            near_weight=_u(rng, ranges.near_weight),
            stray_light=_u(rng, ranges.stray_light),
            wrinkle_haze=_u(rng, ranges.wrinkle_haze),
            wrinkle_transmission=_u(rng, ranges.wrinkle_transmission),
        )
        for _ in range(MAX_LAYERS)
    )
    compress = rng.uniform() < ranges.jpeg_probability
    quality = int(round(_u(rng, ranges.jpeg_quality)))
    return FilmParams(
        layers=stack[:layers],
        wrinkle_scale=_u(rng, ranges.wrinkle_scale),
        veil_gradient=_u(rng, ranges.veil_gradient),
        veil_direction=float(rng.uniform(0, 2 * math.pi)),
        veil_tint=(_u(rng, ranges.veil_tint), _u(rng, ranges.veil_tint)),
        hfov_deg=_u(rng, ranges.hfov_deg),
        exposure=_u(rng, ranges.exposure),
        shot_noise=_u(rng, ranges.shot_noise),
        read_noise=_u(rng, ranges.read_noise),
        # In steps of 0.005 (finer than any camera difference), so the encoding table of
        # each value is computed once per process.
        gamma=round(_u(rng, ranges.gamma) / 0.005) * 0.005,
        jpeg_quality=quality if compress else 0,
        severity=ranges.severity,
    )


#: Wrinkle fields are stored at 1/WRINKLE_STRIDE of the image size and upsampled bilinearly.
WRINKLE_STRIDE = 4
#: Sensor noise is cut from a fixed bank of standard normal noise at a random offset
#: (drawing 1M normals per image would cost more than the rest of the model).
NOISE_BANK_SIZE = 1024
_NOISE_BANK: np.ndarray | None = None


def noise_bank() -> np.ndarray:
    """(1024, 1024, 3) float32 standard normal noise, the same in every process."""
    global _NOISE_BANK
    if _NOISE_BANK is None:
        _NOISE_BANK = np.random.default_rng(20261212).standard_normal(
            (NOISE_BANK_SIZE, NOISE_BANK_SIZE, 3), dtype=np.float32)
    return _NOISE_BANK


@dataclass
class NoiseFields:
    """The random images a film needs, drawn once per (film, image size).

    Attributes:
        wrinkles: (MAX_LAYERS, ceil(H/4), ceil(W/4)) float32 smooth fields, zero mean and
            unit standard deviation, one per layer (where the film is thicker: more haze,
            less light); :meth:`wrinkle` upsamples one to (H, W).
        sensor: (H, W, 3) float32 standard normal sensor noise.
    """

    wrinkles: np.ndarray
    sensor: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.sensor.shape[:2]

    def wrinkle(self, k: int, height: int, width: int) -> np.ndarray:
        """Layer ``k``'s wrinkle field at (height, width), bilinear (half-pixel centres)."""
        return cv2.resize(self.wrinkles[k], (width, height), interpolation=cv2.INTER_LINEAR)


def sample_fields(rng: np.random.Generator, params: FilmParams, height: int, width: int) -> NoiseFields:
    """Draw the wrinkle fields and sensor noise for an image of ``height`` x ``width``.

    Wrinkles: white noise on a coarse grid (cells of ``wrinkle_scale`` × the longer side),
    upsampled bicubically, normalised to zero mean and unit standard deviation. Sensor
    noise: a crop of :func:`noise_bank` at a random offset, randomly flipped (fresh noise
    when the image is larger than the bank).
    """
    cells = max(2, int(round(1.0 / params.wrinkle_scale)))
    long_side = max(height, width)
    gh = max(2, int(round(cells * height / long_side)) + 1)
    gw = max(2, int(round(cells * width / long_side)) + 1)
    sh, sw = -(-height // WRINKLE_STRIDE), -(-width // WRINKLE_STRIDE)
    wr = np.empty((MAX_LAYERS, sh, sw), np.float32)
    for k in range(MAX_LAYERS):
        coarse = rng.standard_normal((gh, gw)).astype(np.float32)
        f = cv2.resize(coarse, (sw, sh), interpolation=cv2.INTER_CUBIC)
        f -= f.mean()
        wr[k] = f / max(float(f.std()), 1e-6)
    return NoiseFields(wrinkles=wr, sensor=sample_sensor_noise(rng, height, width))


def sample_sensor_noise(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """(H, W, 3) float32 standard normal noise: a randomly placed and flipped crop of
    :func:`noise_bank` (fresh noise when the image is larger than the bank)."""
    if height <= NOISE_BANK_SIZE and width <= NOISE_BANK_SIZE:
        y0 = int(rng.integers(0, NOISE_BANK_SIZE - height + 1))
        x0 = int(rng.integers(0, NOISE_BANK_SIZE - width + 1))
        crop = noise_bank()[y0:y0 + height, x0:x0 + width]
        if rng.uniform() < 0.5:
            crop = crop[::-1]
        if rng.uniform() < 0.5:
            crop = crop[:, ::-1]
        return np.ascontiguousarray(crop)
    return rng.standard_normal((height, width, 3), dtype=np.float32)
