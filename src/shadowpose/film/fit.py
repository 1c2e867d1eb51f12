"""Film identification: fit the simulator's film to unlabeled footage of a covered camera.

No clear twin and no labels: the film is found by matching **statistics the film changes** —
per-channel levels and contrast, the luminance's percentiles, the dark channel (the veil), the
gradient and local-contrast distributions, the blur spectrum (energy per octave), the noise
(the Laplacian's median) and the colour cast — between the footage and the simulated film on
clear photos (bundled ones, or the user's clear photos of the scene). :func:`statistics` is
differentiable, and so is the torch film (:mod:`.forward_torch`) with respect to its
parameters, so the fit can follow gradients; a derivative-free search is the alternative.

- ``gradient``: Adam on the parameters (squashed into physical bounds), for 1, 2 and 3 layers;
- ``search``: an evolution strategy — random films, then Gaussian steps around the best, the
  step shrinking (a (1+λ) ES with the 1/5-th success rule's spirit, fixed schedule);
- ``adversarial``: no statistics chosen by us — a small patch discriminator
  (:class:`PatchCritic`) learns to tell footage patches from simulated-film patches, and the
  film's parameters follow its gradient to fool it (a GAN whose generator is the film).
  Each layer count's run is kept as the average of its second half's parameters; the layer
  count is then picked by the statistics distance on the fitting halves, like the others'.

Both are judged by the same **held-out distance**: the footage's frames are split into two
halves and so are the clear photos; a method fits on one half of each, and the distance is the
standardised statistics distance between the other half of the footage and the fitted film
rendered by the numpy simulator (with its JPEG, fresh noise) on the other half of the clear
photos. The camera's JPEG quality, which no gradient reaches, is chosen last by the same
distance on the fitting half. Distances are in units of each statistic's spread over the
footage's frames (so 1 is "as far as one frame from another").

The fitted point becomes a distribution (:class:`~.spec.FilmSpec`): each fitted parameter ±
``SPREAD`` of itself, the wrinkle fields and veil direction as the simulator draws them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .forward import render
from .forward_torch import render_torch
from .params import DEFAULT_RANGES, MAX_LAYERS, FilmParams, LayerParams, sample_fields
from .spec import FilmSpec
from .unfiltered import DARK_WINDOW, FIT_LONG_SIDE, fit_size   # (the fitting size and window: written there)

#: The fitted distribution: each parameter ± this share of its fitted value.
SPREAD = 0.15
#: The adversarial fit's critic sees square patches of this side (pixels at FIT_LONG_SIDE),
#: this many from each image per step.
PATCH, PATCHES_PER_IMAGE = 48, 8

#: The free parameters: name → (low, high, log scale). Bounds wider than the default ranges,
#: so that films heavier or lighter than the simulator's can be found.
FREE = {
    "haze": (0.03, 0.75, False),
    "roughness_deg": (0.02, 0.45, True),
    "near_lobe_deg": (1.5, 12.0, True),
    "far_lobe_deg": (6.0, 35.0, True),
    "near_weight": (0.1, 0.95, False),
    "stray_light": (0.0, 0.8, False),
    "exposure": (0.6, 1.4, False),
    "shot_noise": (1e-5, 1e-2, True),
    "read_noise": (1e-4, 2e-2, True),
    "gamma": (0.7, 1.4, False),
    "veil_tint_r": (-0.15, 0.15, False),
    "veil_tint_b": (-0.15, 0.15, False),
}
#: What the fit holds fixed (not identifiable from global statistics: the camera's field of
#: view trades off against the lobes' angles, transmittance against the exposure).
FIXED = {"transmittance": 0.89, "wrinkle_haze": 0.175, "wrinkle_transmission": 0.02, "wrinkle_scale": 0.165,
         "veil_gradient": 0.35, "hfov_deg": 65.0}
JPEG_CHOICES = (0, 40, 55, 70, 85, 95)
STAT_NAMES = (["mean_r", "mean_g", "mean_b", "std_r", "std_g", "std_b", "luma_p02", "luma_p50", "luma_p98",
               "dark_mean", "dark_p90", "grad_p50", "grad_p90", "grad_p99", "local_contrast_mean",
               "local_contrast_p90"] + [f"spectrum_band{k}" for k in range(6)] + ["noise", "cast_rg", "cast_bg"])


# ---------------------------------------------------------------- statistics

def _luma(img: torch.Tensor) -> torch.Tensor:
    return 0.299 * img[0] + 0.587 * img[1] + 0.114 * img[2]


def statistics(img: torch.Tensor) -> torch.Tensor:
    """The film-sensitive statistics (:data:`STAT_NAMES`) of one (3, H, W) float image in [0, 1]
    (sRGB values), as a differentiable (K,) tensor."""
    eps = 1e-4
    y = _luma(img)
    flat = y.flatten()
    q = torch.quantile(flat, torch.tensor([0.02, 0.5, 0.98], device=img.device))
    dark = -F.max_pool2d(-img.amin(dim=0, keepdim=True)[None], DARK_WINDOW, 1, DARK_WINDOW // 2)[0, 0]
    dq = torch.quantile(dark.flatten(), torch.tensor([0.9], device=img.device))
    gx, gy = y[:, 1:] - y[:, :-1], y[1:, :] - y[:-1, :]
    grad = torch.sqrt(gx[:-1] ** 2 + gy[:, :-1] ** 2 + 1e-8).flatten()
    gq = torch.log(torch.quantile(grad, torch.tensor([0.5, 0.9, 0.99], device=img.device)) + 1e-3)
    m = F.avg_pool2d(y[None, None], 9, 1, 4, count_include_pad=False)
    m2 = F.avg_pool2d((y * y)[None, None], 9, 1, 4, count_include_pad=False)
    local = torch.sqrt((m2 - m * m).clamp_min(0) + 1e-8).flatten()
    lq = torch.quantile(local, torch.tensor([0.9], device=img.device))
    bands = _spectrum_bands(y)
    lap = y[1:-1, 1:-1] * 4 - y[:-2, 1:-1] - y[2:, 1:-1] - y[1:-1, :-2] - y[1:-1, 2:]
    noise = torch.log(torch.quantile(lap.abs().flatten(), torch.tensor([0.5], device=img.device)) + 1e-3)
    means = img.mean(dim=(1, 2))
    return torch.cat([means, img.std(dim=(1, 2)), q, dark.mean()[None], dq, gq, local.mean()[None], lq, bands,
                      noise, (means[0] / (means[1] + eps))[None], (means[2] / (means[1] + eps))[None]])


def _spectrum_bands(y: torch.Tensor, n: int = 6) -> torch.Tensor:
    """log share of the luminance's (mean-removed) power in ``n`` octaves of spatial frequency,
    the highest ending at Nyquist: the blur spectrum."""
    h, w = y.shape
    win = torch.hann_window(h, device=y.device)[:, None] * torch.hann_window(w, device=y.device)[None, :]
    p = torch.fft.rfft2((y - y.mean()) * win).abs() ** 2
    fy = torch.fft.fftfreq(h, device=y.device).abs()[:, None]
    fx = torch.fft.rfftfreq(w, device=y.device)[None, :]
    r = torch.sqrt(fy ** 2 + fx ** 2) / 0.5            # 1 at Nyquist
    total = p.sum() + 1e-8
    out = []
    for k in range(n):
        hi, lo = 2.0 ** (-k), 2.0 ** (-k - 1)
        out.append(torch.log(p[(r > lo) & (r <= hi)].sum() / total + 1e-7))
    return torch.stack(out)


def image_statistics(rgb: np.ndarray) -> np.ndarray:
    """:func:`statistics` of an HxWx3 uint8 image (already at the fitting size), numpy."""
    with torch.no_grad():
        return statistics(torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0).numpy()


@dataclass
class Target:
    """The footage's statistics: their mean over frames and their spread (the unit of distance)."""

    mean: np.ndarray
    scale: np.ndarray
    frames: int

    @classmethod
    def of(cls, frames: list[np.ndarray]) -> "Target":
        s = np.stack([image_statistics(f) for f in frames])
        scale = np.maximum(s.std(axis=0), 0.02 * np.abs(s.mean(axis=0)) + 1e-3)
        return cls(s.mean(axis=0), scale, len(frames))

    def distance(self, stats: np.ndarray) -> float:
        """Root mean square of the standardised differences of mean statistics."""
        return float(np.sqrt(np.mean(((np.asarray(stats) - self.mean) / self.scale) ** 2)))


# ---------------------------------------------------------------- the film as a vector

def to_values(z: torch.Tensor) -> dict:
    """Unconstrained (len(FREE),) → each free parameter within its bounds (tensors)."""
    out = {}
    for k, (name, (lo, hi, log)) in enumerate(FREE.items()):
        s = torch.sigmoid(z[k])
        out[name] = torch.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * s) if log else lo + (hi - lo) * s
    return out


def from_values(values: dict) -> torch.Tensor:
    """The inverse of :func:`to_values` (values clipped just inside their bounds)."""
    z = []
    for name, (lo, hi, log) in FREE.items():
        v = float(values[name])
        s = (math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if log else (v - lo) / (hi - lo)
        s = min(max(s, 1e-3), 1 - 1e-3)
        z.append(math.log(s / (1 - s)))
    return torch.tensor(z, dtype=torch.float32)


def film_params(values: dict, layers: int, veil_direction: float = 0.0, jpeg_quality: int = 0) -> FilmParams:
    """A :class:`FilmParams` of ``layers`` identical layers from fitted values (floats or tensors)."""
    layer = LayerParams(haze=values["haze"], transmittance=FIXED["transmittance"],
                        roughness_deg=values["roughness_deg"], near_lobe_deg=values["near_lobe_deg"],
                        far_lobe_deg=values["far_lobe_deg"], near_weight=values["near_weight"],
                        stray_light=values["stray_light"], wrinkle_haze=FIXED["wrinkle_haze"],
                        wrinkle_transmission=FIXED["wrinkle_transmission"])
    return FilmParams(layers=(layer,) * layers, wrinkle_scale=FIXED["wrinkle_scale"],
                      veil_gradient=FIXED["veil_gradient"], veil_direction=veil_direction,
                      veil_tint=(values["veil_tint_r"], values["veil_tint_b"]), hfov_deg=FIXED["hfov_deg"],
                      exposure=values["exposure"], shot_noise=values["shot_noise"], read_noise=values["read_noise"],
                      gamma=values["gamma"], jpeg_quality=int(jpeg_quality))


def floats(values: dict) -> dict:
    return {k: float(v) for k, v in values.items()}


class Renderer:
    """The clear photos and one fixed set of noise fields per photo: a film's mean statistics."""

    def __init__(self, clear: list[np.ndarray], seed: int = 0) -> None:
        self.clear = clear
        self.tensors = [torch.from_numpy(c).permute(2, 0, 1).contiguous() for c in clear]
        probe = film_params({k: (lo + hi) / 2 for k, (lo, hi, _) in FREE.items()}, MAX_LAYERS)
        rngs = [np.random.default_rng([seed, 31, i]) for i in range(len(clear))]
        self.fields = [sample_fields(g, probe, c.shape[0], c.shape[1]) for g, c in zip(rngs, clear)]
        self.directions = [float(g.uniform(0, 2 * math.pi)) for g in rngs]

    def torch_stats(self, values: dict, layers: int) -> torch.Tensor:
        """Mean statistics of the torch film (differentiable when ``values`` are)."""
        out = [statistics(render_torch(t, film_params(values, layers, d), f))
               for t, f, d in zip(self.tensors, self.fields, self.directions)]
        return torch.stack(out).mean(dim=0)

    def numpy_stats(self, values: dict, layers: int, jpeg_quality: int, seed: int = 1) -> np.ndarray:
        """Mean statistics of the numpy simulator's film (with JPEG), fresh noise per ``seed``."""
        out = []
        for i, (c, d) in enumerate(zip(self.clear, self.directions)):
            p = film_params(floats(values), layers, d, jpeg_quality)
            fields = sample_fields(np.random.default_rng([seed, 37, i]), p, c.shape[0], c.shape[1])
            out.append(image_statistics(render(c, p, fields)))
        return np.mean(out, axis=0)


def _loss(stats: torch.Tensor, target: Target) -> torch.Tensor:
    mean = torch.from_numpy(target.mean).float()
    scale = torch.from_numpy(target.scale).float()
    return (((stats - mean) / scale) ** 2).mean()


#: The start of every fit: the middle of the default film (severity 1).
def default_values() -> dict:
    r = DEFAULT_RANGES
    mid = lambda t: (t[0] + t[1]) / 2  # noqa: E731
    return {"haze": mid(r.haze), "roughness_deg": mid(r.roughness_deg), "near_lobe_deg": mid(r.near_lobe_deg),
            "far_lobe_deg": mid(r.far_lobe_deg), "near_weight": mid(r.near_weight),
            "stray_light": mid(r.stray_light), "exposure": 1.0, "shot_noise": mid(r.shot_noise),
            "read_noise": mid(r.read_noise), "gamma": 1.0, "veil_tint_r": 0.0, "veil_tint_b": 0.0}


@dataclass
class FitResult:
    method: str
    layers: int
    values: dict
    loss: float           # the fit's own distance (fitting halves)
    evaluations: int
    seconds: float


def fit_gradient(renderer: Renderer, target: Target, seconds: float, layers=(1, 2, 3), lr: float = 0.08,
                 max_steps: int = 200) -> FitResult:
    """Adam on the squashed parameters, from the default film, for each layer count (an equal
    share of ``seconds``); the best loss wins."""
    t0, best, evals = time.perf_counter(), None, 0
    for k, n in enumerate(layers):
        z = from_values(default_values()).requires_grad_(True)
        opt = torch.optim.Adam([z], lr=lr)
        stop = t0 + seconds * (k + 1) / len(layers)
        step_best = (math.inf, None)
        for _ in range(max_steps):
            loss = _loss(renderer.torch_stats(to_values(z), n), target)
            evals += 1
            value = float(loss.detach())
            if value < step_best[0]:
                step_best = (value, z.detach().clone())
            opt.zero_grad()
            loss.backward()
            opt.step()
            if time.perf_counter() > stop:
                break
        if best is None or step_best[0] < best.loss:
            best = FitResult("gradient", n, floats(to_values(step_best[1])), step_best[0], 0, 0.0)
    best.evaluations, best.seconds = evals, time.perf_counter() - t0
    return best


def fit_search(renderer: Renderer, target: Target, seconds: float, layers=(1, 2, 3), population: int = 8,
               seed: int = 0, max_rounds: int = 10**6) -> FitResult:
    """An evolution strategy in the squashed space: the default film and random films for
    each layer count, then rounds of ``population`` Gaussian steps around the best (the step
    shrinking from 1.0 to 0.1 over the time budget), no gradients."""
    rng = np.random.default_rng(seed)
    t0, evals = time.perf_counter(), 0

    def score(z: np.ndarray, n: int) -> float:
        nonlocal evals
        evals += 1
        with torch.no_grad():
            return float(_loss(renderer.torch_stats(to_values(torch.from_numpy(z).float()), n), target))

    start = from_values(default_values()).numpy()
    best = min(((score(start, n), start, n) for n in layers), key=lambda t: t[0])
    for _ in range(population):
        z = rng.normal(0.0, 1.5, len(FREE)).astype(np.float32)
        n = int(rng.choice(layers))
        s = score(z, n)
        if s < best[0]:
            best = (s, z, n)
    rounds = 0
    while time.perf_counter() - t0 < seconds and rounds < max_rounds:
        rounds += 1
        progress = max((time.perf_counter() - t0) / seconds, rounds / max_rounds)
        sigma = 1.0 * (0.1 ** progress)
        for _ in range(population):
            z = (best[1] + rng.normal(0.0, sigma, len(FREE))).astype(np.float32)
            n = best[2] if rng.uniform() < 0.8 else int(rng.choice(layers))
            s = score(z, n)
            if s < best[0]:
                best = (s, z, n)
    return FitResult("search", best[2], floats(to_values(torch.from_numpy(best[1]).float())), best[0], evals,
                     time.perf_counter() - t0)


class PatchCritic(nn.Module):
    """The adversarial fit's discriminator: (N, 3, H, W) float images in [0, 1] → (N, 1, H/4, W/4)
    logits ("footage" > 0). Three convolutions, a receptive field of 22 pixels: it judges local
    texture, levels and colour — what the film changes — more than the scenes, which differ
    between the footage and the clear photos anyway."""

    def __init__(self, width: int = 16) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Conv2d(3, width, 4, 2, 1), nn.LeakyReLU(0.2),
                                 nn.Conv2d(width, 2 * width, 4, 2, 1), nn.LeakyReLU(0.2),
                                 nn.Conv2d(2 * width, 1, 3, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def random_patches(images: list[torch.Tensor], per_image: int, generator: torch.Generator,
                   side: int = PATCH) -> torch.Tensor:
    """``per_image`` random (3, side, side) crops of each (3, H, W) image (H, W ≥ side), stacked."""
    out = []
    for img in images:
        h, w = img.shape[1:]
        ys = torch.randint(0, h - side + 1, (per_image,), generator=generator).tolist()
        xs = torch.randint(0, w - side + 1, (per_image,), generator=generator).tolist()
        out += [img[:, y:y + side, x:x + side] for y, x in zip(ys, xs)]
    return torch.stack(out)


def fit_adversarial(renderer: Renderer, frames: list[np.ndarray], target: Target, seconds: float,
                    layers=(1, 2, 3), seed: int = 0, max_steps: int = 200, lr: float = 0.05) -> FitResult:
    """The film as a GAN's generator: for each layer count (an equal share of ``seconds``), a
    fresh :class:`PatchCritic` and the default film; each step renders every clear photo
    through the film (torch, differentiable), the critic learns one step to tell footage
    patches from film patches (logistic loss) and the film's parameters one step to be taken
    for footage (non-saturating loss). A layer count's fit is the mean of its second half's
    parameters (a GAN's last step is a draw); the layer count with the smallest statistics
    distance on the fitting halves wins."""
    t0, best, evals = time.perf_counter(), None, 0
    real = [torch.from_numpy(f).permute(2, 0, 1).float() / 255.0 for f in frames]
    if min(min(t.shape[1:]) for t in real + renderer.tensors) < PATCH:
        raise ValueError(f"the adversarial fit needs images of at least {PATCH} pixels a side")
    bce = F.binary_cross_entropy_with_logits
    for k, n in enumerate(layers):
        torch.manual_seed(seed * 10 + n)
        g = torch.Generator().manual_seed(seed * 10 + n)
        critic = PatchCritic()
        opt_d = torch.optim.Adam(critic.parameters(), lr=2e-3, betas=(0.5, 0.9))
        z = from_values(default_values()).requires_grad_(True)
        opt_z = torch.optim.Adam([z], lr=lr, betas=(0.5, 0.9))
        stop = t0 + seconds * (k + 1) / len(layers)
        history = []
        for _ in range(max_steps):
            values = to_values(z)
            fake = random_patches([render_torch(t, film_params(values, n, d), f)
                                   for t, f, d in zip(renderer.tensors, renderer.fields, renderer.directions)],
                                  PATCHES_PER_IMAGE, g)
            pick = torch.randint(0, len(real), (len(renderer.tensors),), generator=g).tolist()
            footage = random_patches([real[i] for i in pick], PATCHES_PER_IMAGE, g)
            evals += 1
            real_logits, fake_logits = critic(footage), critic(fake.detach())
            loss_d = bce(real_logits, torch.ones_like(real_logits)) + bce(fake_logits, torch.zeros_like(fake_logits))
            opt_d.zero_grad()
            loss_d.backward()
            opt_d.step()
            fooled = critic(fake)
            loss_z = bce(fooled, torch.ones_like(fooled))
            opt_z.zero_grad()
            loss_z.backward()
            opt_z.step()
            history.append(z.detach().clone())
            if time.perf_counter() > stop:
                break
        mean_z = torch.stack(history[len(history) // 2:]).mean(dim=0)
        with torch.no_grad():
            values = to_values(mean_z)
            loss = float(_loss(renderer.torch_stats(values, n), target))
        if best is None or loss < best.loss:
            best = FitResult("adversarial", n, floats(values), loss, 0, 0.0)
    best.evaluations, best.seconds = evals, time.perf_counter() - t0
    return best


def choose_jpeg(renderer: Renderer, target: Target, values: dict, layers: int) -> int:
    """The JPEG quality (0: none) whose numpy film is nearest the footage."""
    return min(JPEG_CHOICES, key=lambda q: target.distance(renderer.numpy_stats(values, layers, q)))


def halves(items: list) -> tuple[list, list]:
    """Alternate items: (fitting half, held-out half)."""
    return items[0::2], items[1::2]


@dataclass
class Identification:
    """The outcome of :func:`identify`: the chosen spec and the comparison of the methods."""

    spec: FilmSpec
    methods: dict         # method → {layers, values, jpeg_quality, fit_loss, held_out, seconds, evaluations}
    statistics: dict      # name → {footage, before, after} (held-out halves)
    before: float         # held-out distance of the default film (2 layers, severity 1)
    after: float          # held-out distance of the chosen fit


#: The identification's methods (:func:`identify`'s ``methods``), and those it runs unless
#: told: the adversarial fit was the furthest from the real film on the unknown-film protocol
#: (docs/benchmarks/your-own-film.md "Which fit finds the film").
METHODS = ("gradient", "search", "adversarial")
DEFAULT_METHODS = ("gradient", "search")


def identify(frames: list[np.ndarray], clear: list[np.ndarray], seconds: float = 60.0,
             methods=DEFAULT_METHODS, seed: int = 0, progress=None, max_steps: int = 200,
             max_rounds: int = 10**6) -> Identification:
    """Fit the film of ``frames`` (covered footage) with each method on halves of the frames
    and the ``clear`` photos (all at :data:`FIT_LONG_SIDE`), judge each by the held-out
    distance, and return the best as a :class:`FilmSpec` (``seconds``: the whole budget;
    ``max_steps`` per layer count of the gradient fit, ``max_rounds`` of the search: limits
    that do not depend on the machine's speed)."""
    if len(frames) < 2 or len(clear) < 2:
        raise ValueError("identify needs at least 2 frames and 2 clear photos")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise ValueError(f"unknown fit method {unknown[0] if unknown else '(none)'!r}; choose from {', '.join(METHODS)}")
    frames = [fit_size(f) for f in frames]
    clear = [fit_size(c) for c in clear]
    fit_frames, held_frames = halves(frames)
    fit_clear, held_clear = halves(clear)
    target, held_target = Target.of(fit_frames), Target.of(held_frames)
    fitting, held = Renderer(fit_clear, seed), Renderer(held_clear, seed + 1)
    results = {}
    share = seconds * 0.85 / len(methods)   # the rest: JPEG choice and the held-out renders
    for m in methods:
        if progress:
            progress(f"identify film ({m})")
        if m == "gradient":
            fit = fit_gradient(fitting, target, share, max_steps=max_steps)
        elif m == "search":
            fit = fit_search(fitting, target, share, seed=seed, max_rounds=max_rounds)
        else:
            fit = fit_adversarial(fitting, fit_frames, target, share, seed=seed, max_steps=max_steps)
        q = choose_jpeg(fitting, target, fit.values, fit.layers)
        stats = held.numpy_stats(fit.values, fit.layers, q, seed=seed + 2)
        results[m] = {"layers": fit.layers, "values": fit.values, "jpeg_quality": q, "fit_loss": fit.loss,
                      "held_out": held_target.distance(stats), "seconds": round(fit.seconds, 1),
                      "evaluations": fit.evaluations, "_stats": stats}
    chosen = min(results, key=lambda m: results[m]["held_out"])
    best = results[chosen]
    default_stats = held.numpy_stats(default_values(), 2, 85, seed=seed + 2)
    table = {name: {"footage": float(held_target.mean[k]), "before": float(default_stats[k]),
                    "after": float(best["_stats"][k])} for k, name in enumerate(STAT_NAMES)}
    for r in results.values():
        r.pop("_stats")
    spec = spec_from_fit(best["values"], best["layers"], best["jpeg_quality"],
                         fit={"method": chosen, "held_out_distance": best["held_out"],
                              "default_film_distance": held_target.distance(default_stats),
                              "methods": results, "frames": len(frames), "clear_photos": len(clear),
                              "fit_long_side": FIT_LONG_SIDE})
    return Identification(spec, results, table, held_target.distance(default_stats), best["held_out"])


def spec_from_fit(values: dict, layers: int, jpeg_quality: int, fit: dict | None = None) -> FilmSpec:
    """The distribution around a fitted film: each parameter ± :data:`SPREAD` of its value
    (within its bounds; the tints ± 0.02), the unfitted ones as :data:`FIXED` and the default
    ranges (wrinkles, veil direction: drawn as the simulator draws them)."""
    def around(name: str) -> tuple[float, float]:
        lo, hi, _ = FREE[name]
        v = values[name]
        return (max(lo, v * (1 - SPREAD)), min(hi, v * (1 + SPREAD)))

    r, b = values["veil_tint_r"], values["veil_tint_b"]
    ranges = replace(
        DEFAULT_RANGES,
        haze=around("haze"), roughness_deg=around("roughness_deg"), near_lobe_deg=around("near_lobe_deg"),
        far_lobe_deg=around("far_lobe_deg"), near_weight=around("near_weight"), stray_light=around("stray_light"),
        exposure=around("exposure"), shot_noise=around("shot_noise"), read_noise=around("read_noise"),
        gamma=around("gamma"), hfov_deg=(FIXED["hfov_deg"], FIXED["hfov_deg"]),
        # the simulator draws red and blue from one range: both fitted values, ± 0.02
        veil_tint=(min(r, b) - 0.02, max(r, b) + 0.02),
        jpeg_quality=(max(30.0, jpeg_quality - 7.0), min(98.0, jpeg_quality + 7.0)) if jpeg_quality else (90.0, 95.0),
        jpeg_probability=1.0 if jpeg_quality else 0.0,
    )
    fitted = {**{k: round(float(v), 6) for k, v in values.items()}, "jpeg_quality": int(jpeg_quality)}
    return FilmSpec(layers=int(layers), ranges=ranges, fitted=fitted, fit=dict(fit or {}))


__all__ = ["DARK_WINDOW", "DEFAULT_METHODS", "FIT_LONG_SIDE", "FREE", "METHODS", "Identification", "PatchCritic", "STAT_NAMES", "Target", "identify", "image_statistics",
           "spec_from_fit", "statistics"]
