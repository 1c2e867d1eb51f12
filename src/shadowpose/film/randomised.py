"""A randomised film family: each part of the film drawn from a wide range, component by component.

The first three families are models of a film — each a guess at the physics, with its own
habits (the first's Gaussian lobes, the second's Moffat glow, the third's creases). This one
is domain randomisation (Tobin et al., IROS 2017): it does not model one film well, it draws
each component of any film from a range wide enough that a real one is likely inside it, so a
network trained on it cannot lean on one simulator's habits. Per image, in linear light::

    L = T · [ u(x) · B_σ ∗ (J · t(x))  +  (1 − u(x)) · K_shape,r ∗ J ]  +  A · c · V(x)  +  G(x)

- ``u(x) = Π (1 − s_i)`` modulated by a smooth field: the light that crosses the layers unscattered;
- ``B_σ``: a Gaussian defocus of that light; ``t(x)``: the film's own texture (its thickness,
  out of focus at the camera's distance), a multiplicative field of random grain and blur;
- ``K_shape,r``: the scattered light's kernel, its **shape drawn** (Gaussian, Moffat, exponential
  or disk, or a mix of two) and its width growing with the layers;
- ``A · c · V``: a veil (a share of the scene's mean light) of a colour ``c`` with a vignette
  ``V`` around a random centre; ``G``: zero to three glare spots of the room's lamps;

then a camera drawn as widely: exposure on the mean, median or a high percentile; a tone curve
(a power law of 1.8–2.6 or sRGB, an S-curve, a highlight knee), white balance and saturation
errors, Poisson–Gaussian sensor noise and row banding, lost resolution, JPEG.

Each component has a strength (``RandomisedOptions``, 1 = the ranges below, 0 = the component
off, up to 2 = twice as wide), so an ablation can take one away (benchmarks/pose/film_families.py).
Used for training (the pose trainer's ``film_families``) and as one more held-out family.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import cv2
import numpy as np

from ..checks import check_image
from .second import disk_kernel, moffat_kernel, smooth_field
from .third import exponential_kernel

#: Version of the randomised family; evaluations record it.
RANDOMISED_FILM_VERSION = "1.0"
MAX_LAYERS = 3
KERNEL_SHAPES = ("gaussian", "moffat", "exponential", "disk")
#: The largest strength of a component (twice the default ranges' spread).
MAX_STRENGTH = 2.0


@dataclass(frozen=True)
class RandomisedOptions:
    """The strength of each component, in [0, :data:`MAX_STRENGTH`]: 1 draws from the module's
    ranges, 0 turns the component off, between them the ranges shrink toward "none"."""

    blur: float = 1.0       # the scattered light's kernel width and the defocus of the rest
    haze: float = 1.0       # how much light the layers scatter, and the veil
    texture: float = 1.0    # the film's thickness texture and unevenness
    colour: float = 1.0     # the veil's colour cast, white balance and saturation errors
    tone: float = 1.0       # the tone curve's departures from a plain 2.2 power law, and exposure
    vignette: float = 1.0
    glare: float = 1.0
    noise: float = 1.0      # sensor noise and row banding
    camera: float = 1.0     # lost resolution and JPEG

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= MAX_STRENGTH:
                raise ValueError(f"{f.name}: a strength in [0, {MAX_STRENGTH:g}], got {value!r}")


@dataclass(frozen=True)
class RandomisedFilm:
    """One draw of the randomised family (widths are shares of the image's width)."""

    layers: int
    scatter: tuple[float, ...]         # per layer: share of the light scattered
    kernel: tuple[str, str]            # the scattered light's kernel shapes (mixed half and half)
    glow_width: tuple[float, ...]      # per layer: the kernel's width
    moffat_beta: float
    defocus_px: float                  # σ of the unscattered light's blur (pixels at 640 wide)
    transmittance: float               # of all layers together
    veil: float                        # the veil's share of the scene's mean light
    cast: tuple[float, float, float]   # the veil's and the film's colour (RGB gains)
    texture: float                     # amplitude of the film's thickness texture
    texture_blur_px: float             # its defocus (pixels at 640 wide)
    unevenness: float                  # the scattering's variation over the image
    vignette: float
    centre: tuple[float, float]
    glare: tuple[tuple[float, float, float, float], ...]   # per lamp: (x, y, strength, size)
    exposure_rule: str                 # "mean", "median" or "p98"
    exposure: float                    # the rule's luminance is brought to this (encoded)
    gamma: float                       # 0: the sRGB curve
    contrast: float                    # the S-curve's strength
    knee: float                        # encoded highlights above this are compressed (1: none)
    wb_gain: tuple[float, float]       # red and blue
    saturation: float
    shot_noise: float                  # Poisson part: σ² = shot · x + read² (linear, full scale 1)
    read_noise: float
    banding: float                     # σ of the row banding (linear)
    downscale: float                   # lost resolution (1: none)
    jpeg_quality: int                  # 0: no JPEG
    field_seed: int                    # the texture and unevenness fields: one film, one pattern


def _strength(lo: float, hi: float, strength: float, none: float) -> tuple[float, float]:
    """The range (lo, hi) scaled toward the value ``none`` (the component off) by ``strength``."""
    return none + strength * (lo - none), none + strength * (hi - none)


def sample_randomised(rng: np.random.Generator, layers: int,
                      options: RandomisedOptions = RandomisedOptions()) -> RandomisedFilm:
    """Draw a film of ``layers`` (0..3) layers; 0 is the camera alone. Every draw samples all
    three layers and keeps the first ``layers``, so one seed gives one film with layers added."""
    if not 0 <= layers <= MAX_LAYERS:
        raise ValueError(f"layers must be 0..{MAX_LAYERS}, got {layers}")
    o = options

    def u(lo: float, hi: float, strength: float = 1.0, none: float = 0.0) -> float:
        a, b = _strength(lo, hi, strength, none)
        return float(rng.uniform(min(a, b), max(a, b)))

    def per_layer(lo: float, hi: float, strength: float) -> tuple[float, ...]:
        a, b = _strength(lo, hi, strength, 0.0)
        return tuple(float(x) for x in rng.uniform(a, b, MAX_LAYERS)[:layers])

    shapes = rng.choice(len(KERNEL_SHAPES), 2)
    n_lamps = int(rng.integers(0, 4))
    glare = tuple((float(rng.uniform(0.05, 0.95)), float(rng.uniform(0.0, 0.6)), u(0.1, 1.0, o.glare),
                   float(rng.uniform(0.01, 0.05))) for _ in range(n_lamps))
    return RandomisedFilm(
        layers=layers,
        scatter=tuple(min(0.9, s) for s in per_layer(0.2, 0.6, o.haze)),
        kernel=(KERNEL_SHAPES[int(shapes[0])], KERNEL_SHAPES[int(shapes[1])]),
        glow_width=per_layer(0.008, 0.06, o.blur),
        moffat_beta=float(rng.uniform(1.3, 3.0)),
        defocus_px=u(0.0, 2.0, o.blur) if layers else 0.0,
        transmittance=float(np.prod(rng.uniform(0.78, 0.95, MAX_LAYERS)[:layers])),
        veil=u(0.0, 0.25, o.haze) * layers / MAX_LAYERS,
        cast=(u(0.92, 1.08, o.colour, 1.0), 1.0, u(0.88, 1.05, o.colour, 1.0)),
        texture=u(0.0, 0.15, o.texture) if layers else 0.0,
        texture_blur_px=float(rng.uniform(1.0, 12.0)),
        unevenness=u(0.0, 0.35, o.texture),
        vignette=u(0.0, 0.5, o.vignette),
        centre=(float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.1, 0.7))),
        glare=glare if o.glare > 0 and layers else (),
        exposure_rule=("mean", "median", "p98")[int(rng.integers(0, 3))] if o.tone > 0 else "mean",
        exposure=u(0.35, 0.6, o.tone, 0.46),
        gamma=0.0 if o.tone > 0 and rng.uniform() < 0.3 else u(1.8, 2.6, o.tone, 2.2),
        contrast=u(-0.1, 0.4, o.tone),
        knee=u(0.7, 1.0, o.tone, 1.0),
        wb_gain=(u(0.85, 1.15, o.colour, 1.0), u(0.85, 1.15, o.colour, 1.0)),
        saturation=u(0.6, 1.15, o.colour, 1.0),
        shot_noise=u(0.0, 0.0015, o.noise),
        read_noise=u(0.0005, 0.006, o.noise),
        banding=u(0.0, 0.003, o.noise),
        downscale=u(1.0, 2.2, o.camera, 1.0),
        jpeg_quality=int(rng.integers(35, 96)) if rng.uniform() < min(1.0, 0.9 * o.camera) else 0,
        field_seed=int(rng.integers(2**31)),
    )


def _kernel(shape: str, r_px: float, beta: float) -> np.ndarray:
    if shape == "gaussian":
        half = max(1, int(np.ceil(3 * r_px)))
        g = cv2.getGaussianKernel(2 * half + 1, max(r_px, 0.3)).astype(np.float32)
        return g @ g.T
    if shape == "moffat":
        return moffat_kernel(max(r_px, 0.5), beta)
    if shape == "exponential":
        return exponential_kernel(max(r_px / 2, 0.3))   # the same spread as a Gaussian of r
    return disk_kernel(max(1.5 * r_px, 0.5))


def _blur(lin: np.ndarray, shape: str, r_px: float, beta: float) -> np.ndarray:
    """``lin`` through the kernel, at a quarter of the size when the kernel is wide (the glow is smooth)."""
    h, w = lin.shape[:2]
    d = 4 if r_px > 12 and min(h, w) >= 64 else 1
    small = cv2.resize(lin, (max(1, w // d), max(1, h // d)), interpolation=cv2.INTER_AREA) if d > 1 else lin
    out = cv2.filter2D(small, -1, _kernel(shape, r_px / d, beta), borderType=cv2.BORDER_REFLECT_101)
    return cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR) if d > 1 else out


def _srgb_encode(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


def render_randomised(rgb: np.ndarray, film: RandomisedFilm, rng: np.random.Generator) -> np.ndarray:
    """``rgb`` (HxWx3 uint8) as a camera under ``film`` sees it (HxWx3 uint8). ``rng`` draws
    the image's noise; the texture and unevenness fields come from ``film.field_seed``."""
    check_image(rgb, "rgb", min_size=8)
    h, w = rgb.shape[:2]
    scale = w / 640.0
    lin = (rgb.astype(np.float32) / 255.0) ** 2.2
    out = lin
    cast = np.asarray(film.cast, np.float32)
    if film.layers:
        field = np.random.default_rng(film.field_seed)
        uneven = 1.0 + film.unevenness * smooth_field(field, h, w)
        u = np.clip(float(np.prod([1.0 - s for s in film.scatter])) / uneven, 0.0, 1.0)[..., None]
        grain = field.standard_normal((h, w)).astype(np.float32)
        grain = cv2.GaussianBlur(grain, (0, 0), max(0.5, film.texture_blur_px * scale))
        grain /= max(float(grain.std()), 1e-6)
        texture = np.clip(1.0 + film.texture * grain, 0.5, 1.5)[..., None]
        sharp = lin * texture
        if film.defocus_px * scale > 0.3:
            sharp = cv2.GaussianBlur(sharp, (0, 0), film.defocus_px * scale)
        r = w * float(np.sqrt(np.sum(np.square(film.glow_width))))
        glow = 0.5 * (_blur(lin, film.kernel[0], r, film.moffat_beta) + _blur(lin, film.kernel[1], r, film.moffat_beta))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        d2 = ((xx / w - film.centre[0]) ** 2 + (yy / h - film.centre[1]) ** 2) / 0.5
        vignette = (1.0 + film.vignette * np.clip(1.0 - d2, 0.0, 1.0))[..., None]
        out = film.transmittance * (u * sharp + (1.0 - u) * glow) * cast
        out = out + film.veil * float(lin.mean()) * vignette * cast
        for x, y, strength, size in film.glare:
            spot = np.exp(-((xx / w - x) ** 2 + (yy / h - y) ** 2) / (2 * size * size))
            out = out + (strength * float(lin.mean()) * spot)[..., None]
    else:   # the camera alone still vignettes
        rho2 = ((np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5) ** 2)[None, :] + \
            ((np.arange(h, dtype=np.float32) / max(h - 1, 1) - 0.5) ** 2)[:, None]
        out = out * (1.0 - film.vignette * 0.5 * rho2 / 0.5)[..., None]
    # the camera: noise in linear light before the gain, exposure, colour, tone curve
    variance = film.shot_noise * np.clip(out, 0.0, None) + film.read_noise ** 2
    out = out + rng.standard_normal(out.shape).astype(np.float32) * np.sqrt(variance)
    out = out + rng.normal(0.0, film.banding, (h, 1, 1)).astype(np.float32)
    luma = out @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    level = {"mean": float(luma.mean()), "median": float(np.median(luma)),
             "p98": float(np.percentile(luma, 98)) * 0.25}[film.exposure_rule]
    out = out * ((film.exposure ** 2.2) / max(level, 1e-4))
    out = out * np.array([film.wb_gain[0], 1.0, film.wb_gain[1]], np.float32)
    grey = (out @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
    out = np.clip(grey + film.saturation * (out - grey), 0.0, 1.0)
    v = _srgb_encode(out) if film.gamma == 0.0 else out ** (1.0 / film.gamma)
    v = v + film.contrast * (v - 0.5) * (1.0 - np.abs(2.0 * v - 1.0))
    if film.knee < 1.0:
        k = film.knee
        v = np.where(v > k, k + (1.0 - k) * np.tanh((v - k) / (1.0 - k)), v)
    code = np.clip(255.0 * v, 0, 255).astype(np.uint8)
    if film.downscale > 1.05:
        small = cv2.resize(code, (max(8, round(w / film.downscale)), max(8, round(h / film.downscale))),
                           interpolation=cv2.INTER_AREA)
        code = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    if film.jpeg_quality:
        ok, buf = cv2.imencode(".jpg", code[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, film.jpeg_quality])
        if not ok:
            raise RuntimeError("OpenCV could not JPEG-encode the image")
        code = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
    return np.ascontiguousarray(code)


def simulate_randomised(rgb: np.ndarray, layers: int, seed: int | list[int] | None = None,
                        options: RandomisedOptions = RandomisedOptions()) -> tuple[np.ndarray, RandomisedFilm]:
    """Draw a film of ``layers`` layers and render ``rgb`` through it: (image, film)."""
    g = np.random.default_rng(seed)
    film = sample_randomised(g, layers, options)
    return render_randomised(rgb, film, g), film
