"""``shadowpose evaluate``: pose and image-quality metrics of an enhancer on a pair folder.

For every clear image and every film twin of a pair folder (:mod:`shadowpose.data`), the
twin is enhanced, the same pose estimator runs on the clear image and on the enhanced twin,
and the metrics of :mod:`shadowpose.metrics` are computed — per image, then summed (pose
counts) or averaged (quality scores) overall, per number of layers, and per any other
``meta.csv`` column given to ``group_by``.

Per-image results are appended to ``OUT_DIR/cache/*.jsonl`` as they are computed, so a
killed run continues where it stopped; the cache records the settings it was made with and
refuses to mix settings.
"""

from __future__ import annotations

import os
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import __version__
from ..data import PairFolder
from ..enhance import create_enhancer, weights_fingerprint
from ..errors import InputError
from ..io import write_json
from ..io.cache import ResultCache, file_sha256
from ..io.files import json_safe, resolved
from ..metrics.quality import shadow_ratio
from ..metrics.pose import PAPER_FRAME_PX, PAPER_THRESHOLD_PX, TwinCounts, keypoint_threshold, twin_counts
from ..pose import augmentation_options, backend_weights, create_estimator
from ..pose.formats import CocoGroundTruth
from ..pose.openpose import DEFAULT_NET_RESOLUTION, format_resolution
from ..pose.keypoints import Person


@dataclass
class EvalConfig:
    """Settings of an evaluation (recorded in metrics.json and in the cache)."""

    enhancer: str = "none"
    backend: str = "openpose"
    net_resolution: str = format_resolution(DEFAULT_NET_RESOLUTION)
    threshold_relative: float | None = PAPER_THRESHOLD_PX / PAPER_FRAME_PX
    threshold_px: float | None = None
    sseq: bool = False
    brisque: bool = False
    layers: list[int] | None = None
    group_by: list[str] = field(default_factory=list)
    multi_person: bool = False
    #: the backend run on the clear images (None: ``backend``). With a film-adapted backend,
    #: the original network on the clear twin is the reference its keypoints are counted against.
    reference_backend: str | None = None
    #: test-time augmentation of ``backend`` (the reference runs one pass, as the paper's):
    #: input scales whose maps are averaged (None: one pass at ``net_resolution``), and the mirror image.
    scales: list[float] | None = None
    flip: bool = False
    #: the network box: "fixed" (the paper's code's way, and every evaluation recorded in docs/) or
    #: "oriented" (turned to each image's orientation)
    box: str = "fixed"

    def pose_options(self) -> dict:
        """create_estimator's keywords for ``backend`` beyond the box's size: test-time augmentation and
        an oriented box (none when off: the caches of fixed-box evaluations stay valid)."""
        return {**augmentation_options(self.scales, self.flip), **({"box": self.box} if self.box != "fixed" else {})}

    def cache_key(self) -> dict:
        """The settings that change cached per-image results (weights by their checksum)."""
        key = {"enhancer": self.enhancer, "weights_sha256": weights_fingerprint(self.enhancer),
               "backend": self.backend, "net_resolution": self.net_resolution, "multi_person": self.multi_person,
               "sseq": self.sseq, "brisque": self.brisque}
        pose_weights = backend_weights(self.backend)
        if pose_weights is not None:   # a trained pose network: its results change with its weights
            key["pose_weights_sha256"] = file_sha256(pose_weights)
        if self.reference_backend not in (None, self.backend):
            key["reference_backend"] = self.reference_backend
        # absent when off: caches from before stay valid; lists, as the key reads back from JSON
        key.update({k: list(v) if isinstance(v, tuple) else v for k, v in self.pose_options().items()})
        return key


def _record_check(cfg: EvalConfig):
    """The check of a cached record (:class:`~shadowpose.io.cache.ResultCache`): a clear image's
    or a twin's result with every field the report reads, of the right type."""
    from typing import Annotated, Optional

    from pydantic import BaseModel, Field, create_model

    number = Annotated[float, Field(strict=True)]
    triple = Annotated[list[number], Field(min_length=3, max_length=3)]

    class CachedPerson(BaseModel):
        k: Annotated[list[triple], Field(min_length=18, max_length=18)]
        s: number

    quality = {m: (number, ...) for m in ("sseq", "brisque") if getattr(cfg, m)}
    clear = create_model("ClearRecord", people=(list[CachedPerson], ...), **quality,
                         shape=(Annotated[list[Annotated[int, Field(strict=True, gt=0)]],
                                          Field(min_length=2, max_length=2)], ...))
    twin = create_model("TwinRecord", people=(list[CachedPerson], ...), **quality,
                        psnr=(Optional[number], ...), ssim=(number, ...))
    return lambda rec: (clear if rec["key"].startswith("clear/") else twin).model_validate(rec)


def _people_to_json(people: Sequence[Person]) -> list:
    return [{"k": np.round(p.keypoints, 2).tolist(), "s": round(float(p.score), 4)} for p in people]


def _people_from_json(doc: list) -> list[Person]:
    return [Person(np.asarray(d["k"], np.float32), d["s"]) for d in doc]


def _quality(image: np.ndarray, cfg: EvalConfig, sseq_model, where: str) -> dict:
    """SSEQ / BRISQUE of ``image`` as asked; an image they cannot score (below 32 px, uniform)
    is a one-line error naming ``where`` (a score that is not a number is never averaged in)."""
    from ..metrics.quality import brisque, sseq

    out = {}
    try:
        if cfg.sseq:
            out["sseq"] = sseq(image, sseq_model)
        if cfg.brisque:
            out["brisque"] = brisque(image)
    except ValueError as exc:
        raise InputError(f"{where}: {exc} (evaluate without --sseq/--brisque, or leave the image out)") from None
    return out


def evaluate_pairs(
    pair_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    cfg: EvalConfig = EvalConfig(),
    gt: str | os.PathLike | None = None,
    sseq_model: str | os.PathLike | None = None,
    progress: bool = True,
    estimator=None,
) -> dict:
    """Evaluate ``cfg.enhancer`` on a pair folder; writes OUT_DIR and returns metrics.json's content.

    Args:
        estimator: a ready pose estimator (default: built from ``cfg.backend``).
    """
    from ..metrics.quality import SSIM_WINDOW, psnr, ssim
    from ..metrics.sseq import resolve_model_path

    folder = PairFolder(pair_dir, layers=cfg.layers)
    for col in cfg.group_by:
        if folder.meta and col not in next(iter(folder.meta.values())):
            raise InputError(f"{folder.root / 'meta.csv'}: has no column {col!r} for --group-by")
        if not folder.meta:
            raise InputError(f"{folder.root}: no meta.csv, so nothing to --group-by")
    if cfg.sseq:
        sseq_model = resolve_model_path(sseq_model)  # fail before any work
    gt_path = gt or folder.annotations
    ground_truth = CocoGroundTruth(gt_path) if gt_path else None
    out = Path(out_dir)
    enhancer = create_enhancer(cfg.enhancer)
    if estimator is None:
        estimator = create_estimator(cfg.backend, net_resolution=cfg.net_resolution, multi_person=cfg.multi_person,
                                     **cfg.pose_options())
    same = cfg.reference_backend in (None, cfg.backend) and not cfg.pose_options()
    reference = estimator if same else create_estimator(
        cfg.reference_backend or cfg.backend, net_resolution=cfg.net_resolution, multi_person=cfg.multi_person)
    key = {**cfg.cache_key(), "estimator": type(estimator).__name__, "pairs": str(resolved(folder.root)),
           "pairs_meta_sha256": file_sha256(folder.root / "meta.csv")}
    cache = ResultCache(out / "cache", key, check=_record_check(cfg))

    pairs = list(folder)
    todo = [p for p in pairs if cache.get(f"twin/{p.layers}/{p.name}") is None]
    try:
        bar = tqdm(total=len(pairs), initial=len(pairs) - len(todo), desc=f"evaluate {cfg.enhancer}",
                   unit="pair", disable=not progress or None, file=sys.stderr)
        for pair in todo:
            clear_key = f"clear/{pair.name}"
            clear, shadow = pair.load()
            if min(clear.shape[:2]) < SSIM_WINDOW:
                raise InputError(f"{pair.clear_path}: {clear.shape[1]}x{clear.shape[0]} is too small to compare "
                                 f"(SSIM needs at least {SSIM_WINDOW}x{SSIM_WINDOW})")
            crec = cache.get(clear_key)
            if crec is None:
                crec = cache.put(clear_key, {"people": _people_to_json(reference.predict(clear)),
                                             **_quality(clear, cfg, sseq_model, str(pair.clear_path)), "shape": list(clear.shape[:2])})
            enhanced = enhancer.enhance(shadow)
            if enhanced.shape != clear.shape:
                raise InputError(f"enhancer {cfg.enhancer} changed the size of {pair.shadow_path}")
            cache.put(f"twin/{pair.layers}/{pair.name}", {
                "people": _people_to_json(estimator.predict(enhanced)),
                **_quality(enhanced, cfg, sseq_model, f"{pair.shadow_path} enhanced by {cfg.enhancer}"),
                "psnr": json_safe(psnr(clear, enhanced)), "ssim": ssim(clear, enhanced),
            })
            bar.update(1)
        bar.close()
    finally:
        cache.close()

    rows = []
    for pair in pairs:
        crec = cache.get(f"clear/{pair.name}")
        trec = cache.get(f"twin/{pair.layers}/{pair.name}")
        thr = keypoint_threshold(tuple(crec["shape"]), cfg.threshold_relative, cfg.threshold_px)
        clear_people, twin_people = _people_from_json(crec["people"]), _people_from_json(trec["people"])
        c = twin_counts(clear_people, twin_people, thr)
        row = {"name": pair.name, "layers": pair.layers, "n_c": c.n_c, "n_e": c.n_e, "n_te": c.n_te,
               "kr": c.kr, "dr": c.dr, "smap": c.smap, "threshold_px": round(thr, 3),
               "psnr": trec["psnr"], "ssim": trec["ssim"]}
        for m in ("sseq", "brisque"):
            if m in crec:
                row[f"{m}_clear"], row[f"{m}_test"] = crec[m], trec[m]
        row["_group"] = tuple(pair.meta.get(col, "") for col in cfg.group_by)
        row["_clear_people"], row["_twin_people"] = clear_people, twin_people
        rows.append(row)

    metrics = {
        "shadowpose_version": __version__,
        "pair_dir": str(folder.root),
        "film_version": sorted({p.meta.get("film_version", "") for p in pairs} - {""}) or None,
        "config": asdict(cfg),
        "n_pairs": len(pairs),
        "overall": aggregate(rows, ground_truth, per_layer_ap=False),
        "by_layers": {str(n): aggregate([r for r in rows if r["layers"] == n], ground_truth)
                      for n in folder.layers},
    }
    if cfg.group_by:
        groups = defaultdict(list)
        for r in rows:
            groups[(r["layers"], *r["_group"])].append(r)
        metrics["groups"] = [{"layers": k[0], **dict(zip(cfg.group_by, k[1:])), **aggregate(v, ground_truth)}
                             for k, v in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0])))]
    if ground_truth is not None:
        metrics["gt"] = str(gt_path)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "metrics.json", metrics, indent=1)
    from .report import write_evaluation_report

    write_evaluation_report(out, metrics, rows)
    return metrics


def aggregate(rows: list[dict], gt: CocoGroundTruth | None = None, per_layer_ap: bool = True) -> dict:
    """Sum pose counts and average quality scores over ``rows`` (see :func:`evaluate_pairs`)."""
    total = TwinCounts()
    for r in rows:
        total = total + TwinCounts(r["n_c"], r["n_e"], r["n_te"], 1)
    out = total.summary()
    for m in ("sseq", "brisque"):
        if rows and f"{m}_clear" in rows[0]:
            # each clear image once, even when it has several twins in these rows
            clear = {r["name"]: r[f"{m}_clear"] for r in rows}
            out[f"{m}_clear"] = float(np.mean(list(clear.values())))
            out[f"{m}_test"] = float(np.mean([r[f"{m}_test"] for r in rows]))
            if m == "sseq":
                try:
                    out["sr"] = shadow_ratio(out["sseq_test"], out["sseq_clear"])
                except ValueError:   # a clear SSEQ that is not positive: no ratio to report
                    out["sr"] = None
    finite_psnr = [r["psnr"] for r in rows if r["psnr"] is not None]
    out["psnr"] = float(np.mean(finite_psnr)) if finite_psnr else None
    out["ssim"] = float(np.mean([r["ssim"] for r in rows])) if rows else None
    names = [r["name"] for r in rows]
    if gt is not None and per_layer_ap and rows and len(set(names)) == len(names):
        from ..metrics.groundtruth import coco_oks_ap, pck

        by_stem = {Path(name).stem: i for name, i in gt.image_id_by_name.items()}
        missing = [n for n in names if n not in by_stem]
        if missing:
            raise InputError(f"{gt.path}: has no image with the stem {missing[0]!r} (for OKS AP)")
        ids = [by_stem[n] for n in names]
        if ids:
            clear_people = {i: r["_clear_people"] for i, r in zip(ids, rows)}
            twin_people = {i: r["_twin_people"] for i, r in zip(ids, rows)}
            # COCOeval's -1 (no labelled person in these images) and a PCK over no labelled
            # keypoint are not results: None ("—" in the report)
            ap = {k: coco_oks_ap(gt, people)["ap"] for k, people in (("clear", clear_people), ("test", twin_people))}
            out["oks_ap_clear"], out["oks_ap_test"] = (v if v >= 0 else None for v in (ap["clear"], ap["test"]))
            scored = pck(gt, clear_people), pck(gt, twin_people)
            defined = scored[0].n_labelled > 0
            out["pck_clear"], out["pck_test"] = (s.pck if defined else None for s in scored)
            out["pck_precision_clear"], out["pck_precision_test"] = (
                s.precision if s.n_reported else None for s in scored)
    return out
