"""A second, independent film model: a check that what was learned on the first one transfers.

Everything this project trains on film comes from one simulator (:mod:`.forward`), so a
network can learn that simulator's habits — its Gaussian lobes, its linear veil ramp, its
noise model — rather than film. This model is written to share none of them; it is used only
to evaluate (``benchmarks/pose/second_film.py``), never to train, so its images are film no
trained network has seen. Per image, in (approximately) linear light:

    L = T · [ u · D_ρ ∗ J  +  (1 − u) · M_r,β ∗ J ]  +  A · c · V(x)

- ``u = Π (1 − s_i)``: the unscattered share after the layers, each scattering a share
  ``s_i``, modulated over the image by a smooth field (the bag is not flat);
- ``D_ρ``: a pillbox (disk) blur of the unscattered light, radii adding in quadrature;
- ``M_r,β``: a Moffat kernel ``(1 + (d / r)²)^(−β)`` — a heavy-tailed glow, unlike the first
  model's Gaussians — whose width grows as the root of the summed squares of the layers';
- ``A``: airlight, a share of the scene's mean light per layer; ``c``: the bag's colour
  (a milky, slightly yellow cast); ``V``: a radial vignette around a random centre;
- ``T``: the layers' transmittance.

Then a camera unlike the first model's: a plain 2.2 power law instead of the sRGB curve,
auto-exposure on the 98th percentile instead of the mean, an S-shaped contrast curve, noise
added to the 8-bit signal (luma and chroma), resolution lost to a down- and up-scaling, and
JPEG always (webcams compress). The ranges are physical guesses, not fitted to any network's
results.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..checks import check_image

#: Version of the second model; evaluations record it.
SECOND_FILM_VERSION = "1.0"
MAX_LAYERS = 3


@dataclass(frozen=True)
class SecondFilm:
    """One draw of the second model (widths are shares of the image's width)."""

    layers: int
    scatter: tuple[float, ...]        # per layer: share of the light scattered into the glow
    glow_width: tuple[float, ...]     # per layer: the Moffat kernel's r
    glow_beta: float                  # the Moffat exponent (smaller: heavier tail)
    disk_px: tuple[float, ...]        # per layer: pillbox radius of the unscattered light (pixels at 640 wide)
    transmittance: tuple[float, ...]  # per layer
    airlight: tuple[float, ...]       # per layer: share of the scene's mean light
    unevenness: float                 # relative variation of the scattering over the image
    cast: tuple[float, float, float]  # RGB gains of the bag's colour
    vignette: float                   # airlight's excess at the vignette's centre
    centre: tuple[float, float]       # the vignette's centre (shares of width and height)
    exposure: float                   # the 98th luminance percentile is brought to this
    contrast: float                   # strength of the S-curve (0: none)
    noise: float                      # σ of the 8-bit noise, in code values
    softening: float                  # down-scaling factor of the camera's processing
    jpeg_quality: int
    field_seed: int                   # seeds the unevenness field: one film, one field, whatever the frame

    def to_row(self) -> dict:
        """Flat meta.csv columns (tuples joined by ``;``)."""
        return {k: ";".join(f"{x:.4g}" for x in v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def sample_second(rng: np.random.Generator, layers: int) -> SecondFilm:
    """Draw a film of ``layers`` (0..3) layers; 0 is the camera alone.

    Every draw samples all three layers and keeps the first ``layers``, so one seed gives
    one film with layers added (as :func:`shadowpose.film.sample_params` does).
    """
    if not 0 <= layers <= MAX_LAYERS:
        raise ValueError(f"layers must be 0..{MAX_LAYERS}, got {layers}")

    def per_layer(lo: float, hi: float) -> tuple[float, ...]:
        return tuple(float(x) for x in rng.uniform(lo, hi, MAX_LAYERS)[:layers])

    return SecondFilm(
        layers=layers,
        scatter=per_layer(0.30, 0.55),
        glow_width=per_layer(0.015, 0.045),
        glow_beta=float(rng.uniform(1.5, 2.5)),
        disk_px=per_layer(0.4, 1.2),
        transmittance=per_layer(0.82, 0.90),
        airlight=per_layer(0.04, 0.18),
        unevenness=float(rng.uniform(0.05, 0.30)),
        cast=(float(rng.uniform(0.98, 1.04)), 1.0, float(rng.uniform(0.90, 1.0))),
        vignette=float(rng.uniform(0.0, 0.5)),
        centre=(float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.1, 0.6))),
        exposure=float(rng.uniform(0.75, 0.95)),
        contrast=float(rng.uniform(0.0, 0.35)),
        noise=float(rng.uniform(1.0, 4.0)),
        softening=float(rng.uniform(1.0, 1.8)),
        jpeg_quality=int(rng.integers(45, 81)),
        field_seed=int(rng.integers(2**31)),
    )


def moffat_kernel(r_px: float, beta: float, reach: float = 4.0) -> np.ndarray:
    """Normalised 2-D Moffat kernel ``(1 + (d/r)²)^(−β)``, cut at ``reach``·r (float32)."""
    half = max(1, int(np.ceil(reach * r_px)))
    y, x = np.mgrid[-half:half + 1, -half:half + 1].astype(np.float64)
    k = (1.0 + (x * x + y * y) / (r_px * r_px)) ** (-beta)
    return (k / k.sum()).astype(np.float32)


def disk_kernel(radius_px: float) -> np.ndarray:
    """Normalised pillbox of radius ``radius_px`` (anti-aliased by 4x supersampling)."""
    half = int(np.ceil(radius_px))
    n = 2 * half + 1
    s = (np.arange(4 * n) + 0.5) / 4 - n / 2
    inside = (s[:, None] ** 2 + s[None, :] ** 2 <= radius_px ** 2).astype(np.float64)
    k = inside.reshape(n, 4, n, 4).mean(axis=(1, 3))
    return (k / k.sum()).astype(np.float32)


def smooth_field(rng: np.random.Generator, height: int, width: int, cells: tuple[int, int] = (3, 4)) -> np.ndarray:
    """(H, W) float32 in [−1, 1]: a few random values, bicubically interpolated."""
    grid = rng.uniform(-1.0, 1.0, (cells[0] + 2, cells[1] + 2)).astype(np.float32)
    return np.clip(cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC), -1.0, 1.0)


def render_second(rgb: np.ndarray, film: SecondFilm, rng: np.random.Generator) -> np.ndarray:
    """``rgb`` (HxWx3 uint8) as a camera under ``film`` sees it (HxWx3 uint8).

    ``rng`` draws the image's noise (a video's frames each draw their own through one film);
    the unevenness field comes from ``film.field_seed``. The same film and seed give the
    same image.
    """
    check_image(rgb, "rgb", min_size=8)
    h, w = rgb.shape[:2]
    scale = w / 640.0
    lin = (rgb.astype(np.float32) / 255.0) ** 2.2
    uneven = 1.0 + film.unevenness * smooth_field(np.random.default_rng(film.field_seed), h, w)
    out = lin
    if film.layers:
        unscattered = float(np.prod([1.0 - s for s in film.scatter]))
        u = np.clip(unscattered / uneven, 0.0, 1.0)[..., None]
        disk = disk_kernel(max(0.5, scale * float(np.sqrt(np.sum(np.square(film.disk_px))))))
        r = w * float(np.sqrt(np.sum(np.square(film.glow_width))))
        glow = cv2.filter2D(lin, -1, moffat_kernel(r, film.glow_beta), borderType=cv2.BORDER_REFLECT_101)
        sharp = cv2.filter2D(lin, -1, disk, borderType=cv2.BORDER_REFLECT_101)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        d2 = ((xx / w - film.centre[0]) ** 2 + (yy / h - film.centre[1]) ** 2) / 0.5
        vignette = (1.0 + film.vignette * np.clip(1.0 - d2, 0.0, 1.0))[..., None]
        air = float(np.sum(film.airlight)) * float(lin.mean()) * vignette * np.asarray(film.cast, np.float32)
        out = float(np.prod(film.transmittance)) * (u * sharp + (1.0 - u) * glow) * np.asarray(film.cast, np.float32)
        out = out + air
    luma = out @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    out = out * (film.exposure / max(float(np.percentile(luma, 98)), 1e-4))
    v = np.clip(out, 0.0, 1.0) ** (1 / 2.2)
    v = v + film.contrast * (v - 0.5) * (1.0 - np.abs(2.0 * v - 1.0))   # S-curve: steeper mid-tones
    noise = rng.normal(0.0, film.noise, (h, w, 1)) + rng.normal(0.0, film.noise / 2, (h, w, 3))
    code = np.clip(255.0 * v + noise, 0, 255).astype(np.uint8)
    if film.softening > 1.01:
        small = cv2.resize(code, (max(8, round(w / film.softening)), max(8, round(h / film.softening))),
                           interpolation=cv2.INTER_AREA)
        code = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    ok, buf = cv2.imencode(".jpg", code[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, film.jpeg_quality])
    if not ok:
        raise RuntimeError("OpenCV could not JPEG-encode the image")
    return np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])


def simulate_second(rgb: np.ndarray, layers: int, seed: int | list[int] | None = None) -> tuple[np.ndarray, SecondFilm]:
    """Draw a film of ``layers`` layers and render ``rgb`` through it: (image, film)."""
    g = np.random.default_rng(seed)
    film = sample_second(g, layers)
    return render_second(rgb, film, g), film
