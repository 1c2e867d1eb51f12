"""A third film family, for evaluation only: a thick, creased bag in front of a cheap camera.

The simulator (:mod:`.forward`) and the second model (:mod:`.second`) both scatter the same
way everywhere on the image (but for smooth haze fields). A real bag is creased: where it is
folded it is thicker and scatters more and wider, and its folds bend the light passing
through them. This family is written to share neither model's forms; no training run uses
it (``benchmarks/pose/unknown_film.py`` scores on it). Per image, in linear light:

    L = V(x) · g · [ u(x) · W(J)  +  (1 − u(x)) · E_r(x) ∗ J ]  +  G(x)

- ``T(x)``: the bag's thickness, in [0, 1]: a smooth field plus sharp crease ridges
  (``1 − |n(x)|`` of a band-limited noise ``n``: thin lines where it crosses zero);
- ``u(x) = Π (1 − s_i · (0.6 + 0.8 T(x)))``: the unscattered share, lower where the bag is thicker;
- ``E_r(x) ∗ J``: a **space-variant** exponential (Laplacian) glow ``exp(−d / r)``, its radius
  growing with the thickness (``r(x) = r_0 · (0.7 + 0.6 T(x))``; r_0 the root of the layers'
  summed squares): four blurs at fixed radii, blended per pixel;
- ``W``: refraction by the folds — the unscattered image displaced by up to a few pixels along
  the thickness field's gradient (a smooth warp);
- ``V(x)``: cos⁴-like vignetting ``1 − v · ρ²`` (ρ: distance from the centre, 1 at the corners);
- ``G(x)``: specular glare of room lamps on the film: 1–3 elongated bright spots with a streak;
- ``g``: the bag's transmittance.

Then a cheap camera: auto-exposure on the median luminance, a white balance error (red and
blue gains), a colour matrix that desaturates, noise with row banding before the gain, a
2.0–2.4 power law with a highlight knee, unsharp-mask sharpening (cheap cameras over-sharpen),
4:2:0 chroma subsampling and JPEG 50–85. Ranges are physical guesses, fixed before any network
was scored on this family and not fitted to any result.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..checks import check_image

#: Version of the third family; evaluations record it.
THIRD_FILM_VERSION = "1.0"
MAX_LAYERS = 3
#: The glow's blur radii, relative to r_0, between which each pixel's radius is blended.
GLOW_RADII = (0.55, 0.8, 1.1, 1.5)


@dataclass(frozen=True)
class ThirdFilm:
    """One draw of the third family (lengths are shares of the image's width unless said)."""

    layers: int
    scatter: tuple[float, ...]        # per layer: share scattered at mean thickness
    glow_radius: tuple[float, ...]    # per layer: the exponential glow's radius r
    transmittance: tuple[float, ...]  # per layer
    crease_strength: float            # how much the creases add to the thickness (0..1)
    crease_scale: float               # size of the crease pattern (share of the width)
    refraction_px: float              # largest displacement by the folds (pixels at 640 wide)
    vignette: float                   # v of 1 − v·ρ²
    glare: tuple[tuple[float, ...], ...]  # per lamp: (x, y, strength, size, angle, elongation)
    exposure: float                   # the median luminance is brought to this (linear)
    wb_gain: tuple[float, float]      # red and blue gains of the white balance error
    saturation: float                 # the colour matrix's saturation (1: none)
    banding: float                    # σ of the row banding (linear, full scale 1)
    noise: float                      # σ of the sensor noise at mid-grey (linear)
    gamma: float                      # the encoding power law is v ** (1 / gamma)
    knee: float                       # highlights above this (encoded) are compressed
    sharpen: float                    # unsharp-mask amount
    jpeg_quality: int
    field_seed: int                   # the thickness field and glare: one film, one pattern

    def to_row(self) -> dict:
        """Flat meta.csv columns (tuples joined by ``;``)."""
        def cell(v):
            if isinstance(v, tuple):
                return ";".join(cell(x) for x in v)
            return f"{v:.4g}" if isinstance(v, float) else v
        return {k: cell(v) for k, v in asdict(self).items()}


def sample_third(rng: np.random.Generator, layers: int) -> ThirdFilm:
    """Draw a film of ``layers`` (0..3) layers; 0 is the camera alone. Every draw samples all
    three layers and keeps the first ``layers`` (one seed: one film with layers added)."""
    if not 0 <= layers <= MAX_LAYERS:
        raise ValueError(f"layers must be 0..{MAX_LAYERS}, got {layers}")

    def per_layer(lo: float, hi: float) -> tuple[float, ...]:
        return tuple(float(x) for x in rng.uniform(lo, hi, MAX_LAYERS)[:layers])

    n_lamps = int(rng.integers(1, 4))
    glare = tuple((float(rng.uniform(0.05, 0.95)), float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.2, 1.2)),
                   float(rng.uniform(0.01, 0.04)), float(rng.uniform(0, np.pi)), float(rng.uniform(1.5, 5.0)))
                  for _ in range(n_lamps))
    return ThirdFilm(
        layers=layers,
        scatter=per_layer(0.25, 0.50),
        glow_radius=per_layer(0.012, 0.035),
        transmittance=per_layer(0.80, 0.90),
        crease_strength=float(rng.uniform(0.3, 0.9)),
        crease_scale=float(rng.uniform(0.10, 0.30)),
        refraction_px=float(rng.uniform(0.5, 3.0)),
        vignette=float(rng.uniform(0.15, 0.5)),
        glare=glare,
        exposure=float(rng.uniform(0.12, 0.22)),
        wb_gain=(float(rng.uniform(0.85, 1.15)), float(rng.uniform(0.85, 1.15))),
        saturation=float(rng.uniform(0.65, 1.0)),
        banding=float(rng.uniform(0.0, 0.004)),
        noise=float(rng.uniform(0.003, 0.012)),
        gamma=float(rng.uniform(2.0, 2.4)),
        knee=float(rng.uniform(0.75, 0.9)),
        sharpen=float(rng.uniform(0.3, 1.0)),
        jpeg_quality=int(rng.integers(50, 86)),
        field_seed=int(rng.integers(2**31)),
    )


def thickness_field(rng: np.random.Generator, height: int, width: int, crease_strength: float,
                    crease_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float32 thickness in [0, 1] and a second smooth field (for the fold's direction).

    A smooth base (a few bicubically interpolated values) plus crease ridges: ``1 − |n|`` of a
    band-limited noise ``n`` scaled to unit spread is close to 1 only along its zero crossings,
    thin lines like a bag's folds.
    """
    def noise(cells_x: int) -> np.ndarray:
        cells_y = max(2, round(cells_x * height / width))
        grid = rng.standard_normal((cells_y + 3, cells_x + 3)).astype(np.float32)
        f = cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)
        return (f - f.mean()) / max(float(f.std()), 1e-6)

    base = noise(3)
    cells = max(2, round(1.0 / crease_scale))
    ridge = np.clip(1.0 - np.abs(noise(cells)) / 0.35, 0.0, 1.0) ** 2
    t = 0.5 + 0.15 * base + crease_strength * ridge
    t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
    return t.astype(np.float32), noise(2)


def exponential_kernel(r_px: float, reach: float = 5.0) -> np.ndarray:
    """Normalised 2-D exponential kernel ``exp(−d / r)``, cut at ``reach``·r (float32)."""
    half = max(1, int(np.ceil(reach * r_px)))
    y, x = np.mgrid[-half:half + 1, -half:half + 1].astype(np.float64)
    k = np.exp(-np.sqrt(x * x + y * y) / max(r_px, 1e-3))
    return (k / k.sum()).astype(np.float32)


def _glow(lin: np.ndarray, r0: float, thickness: np.ndarray) -> np.ndarray:
    """The space-variant glow: blurs at the radii ``GLOW_RADII``·r_0, blended per pixel by
    the local radius r_0·(0.7 + 0.6 T) (computed at a quarter of the size: it is smooth)."""
    h, w = lin.shape[:2]
    d = 4 if min(h, w) >= 64 else 1
    small = cv2.resize(lin, (max(1, w // d), max(1, h // d)), interpolation=cv2.INTER_AREA) if d > 1 else lin
    blurs = [cv2.filter2D(small, -1, exponential_kernel(r0 * k / d), borderType=cv2.BORDER_REFLECT_101)
             for k in GLOW_RADII]
    blurs = [cv2.resize(b, (w, h), interpolation=cv2.INTER_LINEAR) if d > 1 else b for b in blurs]
    want = 0.7 + 0.6 * thickness                       # the pixel's radius relative to r_0
    pos = np.interp(want, GLOW_RADII, np.arange(len(GLOW_RADII))).astype(np.float32)
    out = np.zeros_like(lin)
    for k, b in enumerate(blurs):
        weight = np.clip(1.0 - np.abs(pos - k), 0.0, 1.0)[..., None]
        out += weight * b
    return out


def _glare(film: ThirdFilm, height: int, width: int, level: float) -> np.ndarray:
    """(H, W, 1) float32: the lamps' specular spots with a streak, in units of ``level``."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    out = np.zeros((height, width), np.float32)
    for x, y, strength, size, angle, elongation in film.glare:
        dx, dy = xx - x * width, yy - y * height
        u = (dx * np.cos(angle) + dy * np.sin(angle)) / (size * width * elongation)
        v = (-dx * np.sin(angle) + dy * np.cos(angle)) / (size * width)
        spot = np.exp(-0.5 * (u * u + v * v))
        streak = 0.25 * np.exp(-0.5 * (v / 0.15) ** 2) * np.exp(-np.abs(u) / 3.0)
        out += strength * (spot + streak)
    return (level * out)[..., None]


def render_third(rgb: np.ndarray, film: ThirdFilm, rng: np.random.Generator) -> np.ndarray:
    """``rgb`` (HxWx3 uint8) as a cheap camera behind ``film`` sees it (HxWx3 uint8).

    ``rng`` draws the image's noise; the thickness field and glare come from
    ``film.field_seed``. The same film and seed give the same image.
    """
    check_image(rgb, "rgb", min_size=8)
    h, w = rgb.shape[:2]
    scale = w / 640.0
    lin = (rgb.astype(np.float32) / 255.0) ** 2.2
    out = lin
    if film.layers:
        field_rng = np.random.default_rng(film.field_seed)
        thick, fold = thickness_field(field_rng, h, w, film.crease_strength, film.crease_scale)
        # refraction: the unscattered image displaced along the thickness gradient
        gy, gx = np.gradient(cv2.GaussianBlur(thick, (0, 0), max(1.0, 0.01 * w)))
        norm = max(float(np.abs(gx).max()), float(np.abs(gy).max()), 1e-6)
        shift = film.refraction_px * scale * (0.5 + 0.5 * fold.clip(-1, 1))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        warped = cv2.remap(lin, xx + shift * gx / norm, yy + shift * gy / norm, cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REFLECT_101)
        unscattered = np.ones((h, w), np.float32)
        for s in film.scatter:
            unscattered *= 1.0 - np.clip(s * (0.6 + 0.8 * thick), 0.0, 0.95)
        u = unscattered[..., None]
        r0 = w * float(np.sqrt(np.sum(np.square(film.glow_radius))))
        glow = _glow(lin, r0, thick)
        out = float(np.prod(film.transmittance)) * (u * warped + (1.0 - u) * glow)
        out = out + _glare(film, h, w, float(lin.mean()))
    rho2 = ((np.arange(w, dtype=np.float32) - (w - 1) / 2)[None, :] ** 2
            + (np.arange(h, dtype=np.float32) - (h - 1) / 2)[:, None] ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    out = out * (1.0 - film.vignette * rho2)[..., None]
    # the camera: exposure on the median, noise and banding before the gain
    luma = out @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    gain = film.exposure / max(float(np.median(luma)), 1e-4)
    noise = rng.normal(0.0, 1.0, out.shape).astype(np.float32) * film.noise * np.sqrt(np.clip(out, 0, None) / 0.18 + 0.05)
    band = rng.normal(0.0, film.banding, (h, 1, 1)).astype(np.float32)
    out = (out + noise / gain + band / gain) * gain
    out = out * np.array([film.wb_gain[0], 1.0, film.wb_gain[1]], np.float32)
    grey = (out @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
    out = grey + film.saturation * (out - grey)
    v = np.clip(out, 0.0, 1.0) ** (1.0 / film.gamma)
    k = film.knee
    v = np.where(v > k, k + (1.0 - k) * np.tanh((v - k) / (1.0 - k)), v)
    code = np.clip(255.0 * v, 0, 255).astype(np.float32)
    soft = cv2.GaussianBlur(code, (0, 0), 1.2 * max(scale, 0.5))
    code = np.clip(code + film.sharpen * (code - soft), 0, 255).astype(np.uint8)
    ycc = cv2.cvtColor(code, cv2.COLOR_RGB2YCrCb)
    for c in (1, 2):   # 4:2:0: chroma at half the resolution
        ycc[..., c] = cv2.resize(cv2.resize(ycc[..., c], (max(1, w // 2), max(1, h // 2)),
                                            interpolation=cv2.INTER_AREA), (w, h), interpolation=cv2.INTER_LINEAR)
    code = cv2.cvtColor(ycc, cv2.COLOR_YCrCb2RGB)
    ok, buf = cv2.imencode(".jpg", code[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, film.jpeg_quality])
    if not ok:
        raise RuntimeError("OpenCV could not JPEG-encode the image")
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


def simulate_third(rgb: np.ndarray, layers: int, seed: int | list[int] | None = None) -> tuple[np.ndarray, ThirdFilm]:
    """Draw a film of ``layers`` layers and render ``rgb`` through it: (image, film)."""
    g = np.random.default_rng(seed)
    film = sample_third(g, layers)
    return render_third(rgb, film, g), film
