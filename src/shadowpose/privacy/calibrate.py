"""``shadowpose calibrate``: how strong is the film on *your* camera, and is it strong enough?

The paper's design advice is to choose the number of film layers so that the Shadow Ratio
SR = (SSEQ_shadow − SSEQ_clear) / SSEQ_clear lies in [0.36, 0.45]: weaker films leave people
identifiable, stronger ones cost pose accuracy. A user's covered camera has no clear twin, so
this module compares frame statistics with the simulator's calibration
(``shadowpose/film/calibration.json``, made once by benchmarks/film/calibrate_simulator.py on the
test split's clear photos and their simulated 1/2/3-layer films):

- ``sr``: mean SSEQ of the frames against the mean SSEQ of the clear calibration photos;
- ``contrast``: RMS contrast, the standard deviation of luma in [0, 1] (the film lowers it);
- ``veil``: the mean dark channel (He et al. 2009: the minimum over colours and a 15x15
  window, in [0, 1]), which the film's scattered light lifts.

Each statistic (the mean over frames, as in the calibration) is turned into an equivalent number of layers by
inverting its calibration curve (0 = clear .. 3 layers, piecewise linear); the estimate is the
median of the three. At that equivalent the calibration's expected KR/DR/SmAP of the default
enhancer, its face detection rates (privacy audit) and its SR are interpolated; the advice
uses that SR, since the SR measured on a few frames is noisy (SSEQ varies from scene to scene
by about as much as one more layer changes it). Scenes differ from
COCO photos (a plain wall has little contrast through any film), so the estimate is a guide:
the statistics disagreeing by more than a layer is reported.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..metrics.quality import RECOMMENDED_SR as ADVISED_SR
from ..metrics.quality import shadow_ratio

STATISTICS = ("sr", "contrast", "veil")
#: Statistics that disagree by more layers than this mean frames unlike the reference: a
#: warning, and no advice on the film.
MAX_SPREAD = 1.0


def rms_contrast(rgb: np.ndarray) -> float:
    """Standard deviation of the luma (BT.601) of an HxWx3 uint8 RGB image, in [0, 0.5]."""
    luma = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64) / 255.0
    return float(luma.std())


def dark_channel_mean(rgb: np.ndarray, window: int = 15) -> float:
    """Mean of the dark channel (min over RGB, then a ``window``² minimum filter), in [0, 1]."""
    dark = rgb.min(axis=2)
    dark = cv2.erode(dark, cv2.getStructuringElement(cv2.MORPH_RECT, (window, window)))
    return float(dark.mean() / 255.0)


#: Frames are resized to this longer side first (the COCO calibration photos' size): SSEQ and
#: the dark channel's window depend on the resolution.
CALIBRATION_LONG_SIDE = 640


def frame_statistics(rgb: np.ndarray, sseq_model: str | os.PathLike) -> dict:
    """SSEQ, RMS contrast and mean dark channel of one HxWx3 uint8 RGB frame (at
    :data:`CALIBRATION_LONG_SIDE`)."""
    from ..metrics.quality import sseq

    scale = CALIBRATION_LONG_SIDE / max(rgb.shape[:2])
    if abs(scale - 1.0) > 0.05:
        rgb = cv2.resize(rgb, (round(rgb.shape[1] * scale), round(rgb.shape[0] * scale)),
                         interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    return {"sseq": sseq(rgb, sseq_model), "contrast": rms_contrast(rgb), "veil": dark_channel_mean(rgb)}


def load_calibration(path: str | os.PathLike | None = None) -> dict:
    """The simulator's calibration (the packaged one by default)."""
    if path is None:
        return json.loads(resources.files("shadowpose.film").joinpath("calibration.json").read_text("utf-8"))
    try:
        doc = json.loads(Path(path).read_text("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a calibration file ({exc})") from None
    try:
        _calibration_schema().model_validate(doc)
    except ValueError as exc:   # pydantic's ValidationError
        err = exc.errors()[0] if hasattr(exc, "errors") else {"loc": (), "msg": str(exc)}
        where = ".".join(map(str, err["loc"])) or "file"
        raise InputError(f"{path}: not a calibration file ({where}: {err['msg']}; it needs a positive sseq_clear, "
                         f"and expected, faces and curves for {', '.join(STATISTICS)} by layer count, as "
                         "benchmarks/film/calibrate_simulator.py writes)") from None
    return doc


def _calibration_schema():
    """A calibration file: finite numbers by layer count ("0".."3"), so that no statistic of
    the frames is compared with a curve that is not a number."""
    from typing import Annotated, Optional

    from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

    number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
    layer = Annotated[str, StringConstraints(pattern=r"^\d$")]
    curve = Annotated[dict[layer, number], Field(min_length=2)]

    class Curves(BaseModel):
        model_config = ConfigDict(extra="allow")
        sr: curve
        contrast: curve
        veil: curve

    class Calibration(BaseModel):
        model_config = ConfigDict(extra="allow")
        sseq_clear: Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
        curves: Curves
        expected: Annotated[dict[layer, dict[str, Optional[number]]], Field(min_length=1)]
        faces: dict[layer, dict[str, Optional[number]]] = {}

        @model_validator(mode="after")
        def expected_metrics(self):
            for n, row in self.expected.items():
                missing = {"kr", "dr", "smap"} - set(row)
                if missing:
                    raise ValueError(f"expected.{n} has no {', '.join(sorted(missing))}")
            return self

    return Calibration


def equivalent_layers(value: float, curve: dict) -> float:
    """Invert a calibration curve {"0": v0, .., "3": v3} (monotonic) piecewise linearly.

    Values beyond the 3-layer end are extrapolated along the last segment (capped at 6);
    values beyond the clear end give 0.
    """
    xs = sorted(int(k) for k in curve)
    ys = [float(curve[str(x)]) for x in xs]
    rising = ys[-1] > ys[0]
    if not rising:
        ys, value = [-y for y in ys], -value
    if value <= ys[0]:
        return 0.0
    for (x0, y0), (x1, y1) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        if value <= y1 and y1 > y0:
            return x0 + (value - y0) / (y1 - y0) * (x1 - x0)
    (x0, y0), (x1, y1) = (xs[-2], ys[-2]), (xs[-1], ys[-1])
    slope = (y1 - y0) / (x1 - x0) if y1 > y0 else math.inf
    return min(6.0, x1 + (value - y1) / slope) if slope != math.inf else float(x1)


def interpolate_by_layers(table: dict, layers: float) -> float | None:
    """Linear interpolation of {"0": v, "1": v, ..} at a fractional layer count (clamped)."""
    xs = sorted(int(k) for k in table if table[k] is not None)
    if not xs:
        return None
    ys = [float(table[str(x)]) for x in xs]
    return float(np.interp(min(max(layers, xs[0]), xs[-1]), xs, ys))


def sample_frames(spec: str, max_frames: int) -> list[np.ndarray]:
    """Up to ``max_frames`` frames spread over an image folder, a video file or a camera."""
    from ..io import is_image_path, iter_image_paths, load_image
    from ..stream.sources import open_source

    if max_frames < 1:
        raise InputError(f"--max-frames must be at least 1, got {max_frames}")
    p = Path(spec)
    if p.is_dir() or (p.is_file() and is_image_path(p)):
        paths = iter_image_paths([p])
        idx = np.unique(np.linspace(0, len(paths) - 1, min(max_frames, len(paths))).round().astype(int))
        return [load_image(paths[i]) for i in idx]
    stride = 1
    if p.is_file():
        cap = cv2.VideoCapture(str(p))
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
        cap.release()
        stride = max(1, count // max_frames)
    frames = []
    source = open_source(spec)
    try:
        for frame in source:
            if frame.index % stride == 0:
                frames.append(frame.rgb)
                if len(frames) >= max_frames:
                    break
    finally:
        source.close()
    if not frames:
        raise InputError(f"{spec}: no frame could be read")
    return frames


@dataclass
class Calibration:
    """The result of :func:`calibrate` (``to_json()`` for the file, ``to_markdown()`` for people)."""

    source: str
    n_frames: int
    statistics: dict            # mean per statistic over the frames (sseq, sr, contrast, veil)
    layers_by_statistic: dict   # equivalent layers per statistic
    layers: float               # the median of layers_by_statistic
    expected: dict              # kr, dr, smap of the default enhancer at that equivalent
    faces: dict                 # face detection rate per image kind at that equivalent
    implied_sr: float           # the calibration's SR at that equivalent
    recommendation: str
    warnings: list[str] = field(default_factory=list)
    reference: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return asdict(self)

    def to_markdown(self) -> str:
        f = lambda v, d=3: "—" if v is None else f"{v:.{d}f}"  # noqa: E731
        s, L = self.statistics, self.layers_by_statistic
        lines = [
            f"# Film calibration of `{self.source}`", "",
            f"{self.n_frames} frames; compared with the simulator's calibration ({self.reference.get('made_from', '?')})"
            + (f", as changes from {self.reference['clear_frames']} clear frames of the scene"
               if self.reference.get("clear_frames") else "") + ".", "",
            "| statistic | frames (mean) | equivalent layers |", "|---|---|---|",
            f"| Shadow Ratio SR (SSEQ {f(s['sseq'], 2)} vs clear {f(self.reference.get('sseq_clear'), 2)}) | "
            f"{f(s['sr'])} | {f(L['sr'], 2)} |",
            f"| RMS contrast | {f(s['contrast'])} | {f(L['contrast'], 2)} |",
            f"| mean dark channel (veil) | {f(s['veil'])} | {f(L['veil'], 2)} |",
            "", f"**Equivalent film: {self.layers:.2f} layers** (the median of the three; the simulator's SR there: "
            f"{f(self.implied_sr)}).", "",
            f"Expected with the default enhancer and the openpose backend: KR {f(self.expected.get('kr'))}, "
            f"DR {f(self.expected.get('dr'))}, SmAP {f(self.expected.get('smap'))}.", "",
            "Face detectability (share of faces MediaPipe finds again): "
            + ", ".join(f"{k} {f(v)}" for k, v in self.faces.items()) + ".", "",
            f"**Recommendation:** {self.recommendation}", "",
        ]
        lines += [f"- warning: {w}" for w in self.warnings]
        return "\n".join(lines) + "\n"


def recommend(sr: float, measured_sr: float) -> str:
    """Advice from the SR of the equivalent simulated film ``sr`` (the measured SR of a few
    frames is noisy: SSEQ varies from scene to scene by more than the film changes it)."""
    lo, hi = ADVISED_SR
    said = f"SR {sr:.3f} for the equivalent simulated film (measured on these frames: {measured_sr:.3f})"
    if sr < lo:
        return f"{said} is below the paper's advised range [{lo}, {hi}]: the film hides too little — add a layer."
    if sr > hi:
        return (f"{said} is above the paper's advised range [{lo}, {hi}]: the film costs pose accuracy "
                "for little extra privacy — remove a layer.")
    return f"{said} is within the paper's advised range [{lo}, {hi}]: keep this film."


def _mean_statistics(frames: list[np.ndarray], sseq_model, desc: str, source: str, warnings: list[str]) -> dict:
    """The mean statistics of the frames SSEQ can score (a uniform frame, e.g. a covered lens
    in the dark, has none and is left out, with a warning); none scoreable is an InputError."""
    from tqdm import tqdm

    from ..metrics.quality import NO_REFERENCE_MIN_SIDE

    small = [f for f in frames if min(f.shape[:2]) < NO_REFERENCE_MIN_SIDE]
    if small:
        raise InputError(f"{source}: frames of {small[0].shape[1]}x{small[0].shape[0]} are too small to calibrate "
                         f"(SSEQ needs at least {NO_REFERENCE_MIN_SIDE}x{NO_REFERENCE_MIN_SIDE})")
    stats = []
    for f in tqdm(frames, desc=desc, unit="frame", disable=None, leave=False):
        try:
            stats.append(frame_statistics(f, sseq_model))
        except ValueError:   # SSEQ undefined: no texture at all
            continue
    if not stats:
        raise InputError(f"{source}: none of its {len(frames)} frames can be scored (uniform frames have no "
                         "natural-scene statistics): nothing to calibrate from")
    if len(stats) < len(frames):
        warnings.append(f"{len(frames) - len(stats)} of the {len(frames)} frames of {source} are uniform "
                        "(no statistics) and were left out")
    return {k: float(np.mean([s[k] for s in stats])) for k in ("sseq", "contrast", "veil")}


def relative_curves(cal: dict) -> dict:
    """The calibration curves as changes from the clear image: contrast as a ratio to the clear
    contrast, veil as the share of the way from the clear dark channel to white."""
    c0, v0 = cal["curves"]["contrast"]["0"], cal["curves"]["veil"]["0"]
    return {"sr": cal["curves"]["sr"],
            "contrast": {n: v / c0 for n, v in cal["curves"]["contrast"].items()},
            "veil": {n: (v - v0) / (1 - v0) for n, v in cal["curves"]["veil"].items()}}


def calibrate(frames: list[np.ndarray], sseq_model: str | os.PathLike, source: str = "frames",
              calibration: dict | None = None, clear_frames: list[np.ndarray] | None = None) -> Calibration:
    """Estimate the film's strength from covered-camera frames (see the module docstring).

    Args:
        clear_frames: optional frames of the same scene without the film (take it off once):
            the statistics are then compared as changes from the scene's own clear frames, which
            removes most of the scene's influence (SR is then the paper's definition).
    """
    cal = calibration or load_calibration()
    warnings: list[str] = []
    if clear_frames and clear_frames[0].shape != frames[0].shape:
        # the same camera gives one size: other frames are of another camera or scene
        raise InputError(f"--clear: its frames are {clear_frames[0].shape[1]}x{clear_frames[0].shape[0]}, those of "
                         f"{source} {frames[0].shape[1]}x{frames[0].shape[0]}; the clear reference must be frames "
                         "of the same camera and scene without the film")
    stats = _mean_statistics(frames, sseq_model, "calibrate", source, warnings)
    if clear_frames:
        clear = _mean_statistics(clear_frames, sseq_model, "clear frames", "--clear", warnings)
        if clear["contrast"] <= 0 or clear["veil"] >= 1 or clear["sseq"] <= 0:
            raise InputError("--clear: its frames have no contrast (or no SSEQ to compare with): no reference "
                             "for the changes the film makes")
        stats["sr"] = shadow_ratio(stats["sseq"], clear["sseq"])
        compared = {"sr": stats["sr"], "contrast": stats["contrast"] / clear["contrast"],
                    "veil": (stats["veil"] - clear["veil"]) / (1 - clear["veil"])}
        curves = relative_curves(cal)
    else:
        clear = None
        stats["sr"] = shadow_ratio(stats["sseq"], cal["sseq_clear"])
        compared, curves = stats, cal["curves"]
    by_stat = {k: equivalent_layers(compared[k], curves[k]) for k in STATISTICS}
    usable = [v for v in by_stat.values() if math.isfinite(v)]
    if not usable:   # never a number made of NaN, nor advice from it
        raise InputError(f"{source}: its statistics give no equivalent film (not a number for any of "
                         f"{', '.join(STATISTICS)})")
    by_stat = {k: (v if math.isfinite(v) else None) for k, v in by_stat.items()}
    layers = float(np.median(usable))
    expected = {m: interpolate_by_layers({n: v[m] for n, v in cal["expected"].items()}, layers)
                for m in ("kr", "dr", "smap")}
    kinds = sorted({k for v in cal.get("faces", {}).values() for k in v})
    faces = {k: interpolate_by_layers({n: v.get(k) for n, v in cal["faces"].items()}, layers) for k in kinds}
    implied_sr = interpolate_by_layers(cal["curves"]["sr"], layers)
    spread = max(usable) - min(usable)
    if spread > MAX_SPREAD:
        warnings.append(f"the statistics disagree by {spread:.1f} layers (a scene unlike the calibration photos, "
                        "or a film unlike the simulator's); the estimate is their median"
                        + ("" if clear_frames else "; --clear frames of the same scene without the film help most"))
    if layers > 3.0:
        warnings.append("stronger than 3 simulated layers: the expected accuracy is that of 3 layers, an upper bound")
    if len(frames) < 10:
        warnings.append(f"only {len(frames)} frames: the means are noisy (30 or more frames advised)")
    reference = {k: cal[k] for k in ("made_from", "sseq_clear", "film_version") if k in cal}
    if clear is not None:
        reference.update(clear_frames=len(clear_frames), sseq_clear=clear["sseq"], clear_statistics=clear)
    if spread > MAX_SPREAD or len(usable) < len(STATISTICS):
        # the frames are not comparable with the reference: a median of disagreeing or missing
        # statistics is no ground for advice on the film
        advice = (f"none: the statistics {'disagree by %.1f layers' % spread if spread > MAX_SPREAD else 'are incomplete'}, "
                  "so the equivalent film is too uncertain to advise on"
                  + ("" if clear_frames else " (--clear frames of the same scene without the film make it comparable)"))
    else:
        advice = recommend(implied_sr, stats["sr"])
    return Calibration(source=source, n_frames=len(frames), statistics=stats, layers_by_statistic=by_stat,
                       layers=layers, expected=expected, faces=faces, implied_sr=implied_sr,
                       recommendation=advice, warnings=warnings, reference=reference)
