"""``shadowpose reproduce``: the paper's evaluation, end to end, with this implementation.

From a COCO-style folder (``images/`` and ``person_keypoints.json``), on the photos of its
test split (COCO id divisible by 5; ``--split`` to change):

1. **Pairs with the paper's conditions** (:mod:`.conditions`). Each photo at two *distances*: ``2m`` as taken and
   ``4m`` with the scene shrunk to half its size in the middle of a canvas of the original size
   (padded with the photo's mean colour; keypoints, boxes and areas transformed with it), and a
   *background clutter* label: the edge density (Canny edges per pixel) outside the people's
   boxes, ``cluttered`` above the median of the photos, ``plain`` at or below it — a proxy for
   the paper's public vs private spaces. Both variants of a photo share one simulated film;
   ``distance``, ``clutter`` and ``edge_density`` are meta.csv columns, so
   ``shadowpose evaluate PAIRS --group-by distance clutter`` gives the same tables.
2. **Evaluations** (:func:`shadowpose.experiments.evaluate.evaluate_pairs`, grouped by those columns): the
   film image, the default enhancer, the authors' released MiniRes (``--reference-weights``),
   this project's ``minires``, ``aodnet`` and ``mbllen``, and the loss-ablation runs (committed
   weights in ``--runs``; ``--retrain`` trains them from configs/experiments instead).
3. **Privacy**: :func:`shadowpose.privacy.audit.privacy_audit` (face detectability and fidelity of
   film, enhanced and attacked images) and :func:`shadowpose.calibrate.calibrate` on each
   layer count's film images (does the calibration recover the number of layers?).
4. **One report**: OUT/report.md with PNG figures and OUT/results.json, every number beside
   the paper's where it reports one, with the configuration (weights checksums, budgets,
   seed, pose settings) that produced it.

``--quick`` uses 4 photos and labels everything a smoke run. Every step is resumable (the
evaluations and the audit cache per-image results; the pair folder skips what exists).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from ..io import atomic_path, load_image, write_json
from ..io.reports import fmt, layer_labels, save_figure
from ..pose.openpose import DEFAULT_NET_RESOLUTION, format_resolution
from ..privacy.attacks import default_attacks
from ..privacy.audit import NO_FACES_NOTE, face_chart, found_clear_faces
from . import paper
from .conditions import DISTANCES, build_condition_pairs

QUICK_PHOTOS = 4

#: label → (enhancer spec, key of paper.POSE or None[, pose backend: default openpose]). "{ref}" is
#: --reference-weights.
COMPARISON = {
    "film": ("none", None),
    "default": ("default", None),
    "minires-ref": ("minires-ref:{ref}", "minires"),
    "minires": ("minires", "minires"),
    "aodnet": ("aodnet", "aodnet"),
    "mbllen": ("mbllen", "mbllen"),
    # beyond the paper: no enhancement, the pose network that learned the film (docs/POSE.md)
    "openpose-film": ("none", None, "openpose-film"),
    "openpose-film-fast": ("none", None, "openpose-film-fast"),   # `shadowpose run`'s default
}
#: label → run folder of configs/experiments (the default architecture, 20 CPU minutes each).
ABLATION = {
    "all three losses": "fast-20min",
    "without structural (SSIM)": "fast-20min-no-structural",
    "without perceptual": "fast-20min-no-perceptual",
    "without edge": "fast-20min-no-edge",
}


@dataclass
class ReproduceConfig:
    data: str
    out: str
    quick: bool = False
    limit: int | None = None            # photos (default: all of the split; --quick: 4)
    split: str = "test"
    seed: int = 0
    runs: str = "training"              # committed runs (the ablation)
    retrain: bool = False
    configs: str = "configs/experiments"
    reference_weights: str | None = None
    sseq_model: str | None = None
    comparison: list[str] = field(default_factory=lambda: list(COMPARISON))
    audit_attacks: list[str] = field(default_factory=default_attacks)


# --- the evaluations -------------------------------------------------------------------------

def _file_info(spec: str, path: Path | None, keys: tuple[str, ...]) -> dict:
    """``spec``, and for a weights file its path, checksum and the metadata ``keys`` it has."""
    from ..enhance.weights import read_metadata
    from ..io.files import sha256_of

    info = {"spec": spec}
    if path is not None:
        info["weights"] = str(path)
        info["sha256"] = sha256_of(path)
        if path.suffix == ".safetensors":
            meta = read_metadata(path)
            info.update({k: meta[k] for k in keys if k in meta})
    return info


def _weights_info(spec: str) -> dict:
    """Checksum and training budget of an enhancer spec's weights (from their metadata)."""
    from ..enhance import weights_path

    return _file_info(spec, weights_path(spec), ("arch", "steps", "train_minutes", "crop", "seed", "init"))


def _pose_weights_info(backend: str) -> dict | None:
    """Checksum and training budget of a pose backend's weights file (None: the graph's)."""
    from ..pose import backend_weights

    path = backend_weights(backend)
    return None if path is None else _file_info(backend, path, ("steps", "train_minutes", "crop", "alpha", "soup", "run"))


def _available(spec: str) -> str | None:
    """Why an enhancer cannot run here (None if it can)."""
    from ..enhance import create_enhancer
    from ..errors import ShadowposeError

    try:
        create_enhancer(spec)
    except ShadowposeError as exc:
        return str(exc)
    return None


def retrain_runs(cfg: ReproduceConfig, names: list[str]) -> Path:
    """Train the runs ``names`` from ``cfg.configs`` into OUT/training (resuming, skipping finished)."""
    from ..enhance.train import train

    runs = Path(cfg.out) / "training"
    for name in names:
        config = Path(cfg.configs) / f"{name}.toml"
        if not config.is_file():
            raise InputError(f"{config}: no such experiment configuration (for --retrain)")
        run = runs / name
        if (run / "model.safetensors").is_file():
            continue
        train(config, run, resume=(run / "ckpt" / "latest.json").is_file())
    return runs


def reproduce(cfg: ReproduceConfig, progress: bool = True) -> dict:
    """Run the whole reproduction (see the module docstring); returns results.json's content."""
    from ..privacy.audit import AuditConfig, privacy_audit
    from ..privacy.calibrate import calibrate
    from .evaluate import EvalConfig, evaluate_pairs
    from ..errors import ShadowposeError
    from ..metrics.sseq import resolve_model_path
    from ..pose import create_estimator

    start = time.perf_counter()
    try:
        sseq_model = resolve_model_path(cfg.sseq_model)   # checked before any work
        no_sseq = None
    except ShadowposeError as exc:
        sseq_model, no_sseq = None, (f"{exc}. Every other table is filled; give --sseq-model PATH (the LIVE "
                                     "model.mat of github.com/utlive/SSEQ) or set SHADOWPOSE_SSEQ_MODEL and run "
                                     "again to add the SSEQ / Shadow Ratio table and the calibration check "
                                     "(the rest is reused from the cache)")
    out = Path(cfg.out)
    pairs = build_condition_pairs(cfg.data, cfg.out, cfg.split, cfg.limit or (QUICK_PHOTOS if cfg.quick else None),
                                  cfg.seed, progress)
    estimator = create_estimator("openpose")
    group_by = ["distance", "clutter"]

    def run_eval(label: str, spec: str, sseq: bool = False, backend: str = "openpose") -> dict:
        # always counted against the original network on the clear image
        ecfg = EvalConfig(enhancer=spec, backend=backend, reference_backend="openpose", group_by=group_by, sseq=sseq)
        m = evaluate_pairs(pairs, out / "eval" / label, ecfg, sseq_model=sseq_model, progress=progress,
                           estimator=estimator if backend == "openpose" else None)
        return {"by_layers": m["by_layers"], "groups": m["groups"], "overall": m["overall"],
                "enhancer": _weights_info(spec), "backend": backend, "pose": _pose_weights_info(backend),
                "config": m["config"]}

    results: dict = {"shadowpose_version": __version__, "config": asdict(cfg), "smoke_run": cfg.quick,
                     "pairs": str(pairs), "comparison": {}, "ablation": {}, "skipped": {}}
    if no_sseq:
        results["skipped"]["SSEQ, the Shadow Ratio and the calibration check"] = no_sseq
    for label in cfg.comparison:
        spec, _, *backend = COMPARISON[label]
        if "{ref}" in spec:
            if not cfg.reference_weights:
                results["skipped"][label] = "no --reference-weights (the authors' 200_.h5)"
                continue
            spec = spec.format(ref=cfg.reference_weights)
        why = _available(spec)
        if why:
            results["skipped"][label] = why
            continue
        with_sseq = label == "film" and sseq_model is not None
        results["comparison"][label] = run_eval(label, spec, sseq=with_sseq, backend=(backend or ["openpose"])[0])
        if with_sseq:
            results["sseq"] = sseq_by_distance(out / "eval" / label / "per_image.csv")
    runs = retrain_runs(cfg, list(ABLATION.values())) if cfg.retrain else Path(cfg.runs)
    results["ablation_runs"] = str(runs)
    for label, run in ABLATION.items():
        weights = runs / run / "model.safetensors"
        if not weights.is_file():
            results["skipped"][f"ablation: {label}"] = f"{weights}: not found (commit the runs, or --retrain)"
            continue
        results["ablation"][label] = run_eval(f"ablation-{run}", f"fast:{weights}")

    audit = privacy_audit(pairs, out / "privacy", AuditConfig(enhancer="default", attacks=cfg.audit_attacks),
                          progress=progress)
    results["privacy"] = {"by_layers": audit["by_layers"], "kinds": audit["kinds"], "config": audit["config"]}
    from ..data import PairFolder

    folder = PairFolder(pairs)
    results["calibration"] = {}
    near = [name for name in folder.names if name.endswith("_2m")]   # as the calibration photos: no padding
    for n in folder.layers if sseq_model is not None else []:   # calibrate's statistics include SSEQ
        frames = [load_image(folder.shadow[n][name]) for name in near]
        c = calibrate(frames, sseq_model, source=f"pairs/shadow_L{n} (2m)")
        results["calibration"][str(n)] = {"layers": c.layers, "by_statistic": c.layers_by_statistic,
                                          "sr_measured": c.statistics["sr"], "implied_sr": c.implied_sr}
    results["minutes"] = round((time.perf_counter() - start) / 60, 2)
    write_json(out / "results.json", results, indent=1)
    write_report(out, results)
    return results


def sseq_by_distance(per_image_csv: Path) -> dict:
    """Mean SSEQ of clear and film images and SR by layers and distance, from an evaluation's
    per_image.csv (each clear image counted once)."""
    import csv

    with open(per_image_csv, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    out: dict = {}
    for n in sorted({r["layers"] for r in rows}, key=int):
        out[n] = {}
        for dist in DISTANCES:
            sel = [r for r in rows if r["layers"] == n and r["name"].endswith(f"_{dist}")]
            if not sel:
                continue
            clear = float(np.mean([float(r["sseq_clear"]) for r in sel]))
            film = float(np.mean([float(r["sseq_test"]) for r in sel]))
            out[n][dist] = {"images": len(sel), "sseq_clear": clear, "sseq_film": film, "sr": (film - clear) / clear}
    return out


# --- the report ------------------------------------------------------------------------------

def _budget(info: dict) -> str:
    bits = []
    if "train_minutes" in info:
        bits.append(f"{info['train_minutes']:g} CPU-min")
    if "steps" in info:
        bits.append(f"{info['steps']} steps")
    if "crop" in info:
        bits.append(f"{info['crop']}² crops")
    if info.get("init"):
        bits.append(f"from {info['init']}")
    if "alpha" in info:   # a weight-space ensemble with the original network (docs/POSE.md)
        bits.append(f"{info['alpha']:g} × the run + {1 - info['alpha']:g} × the original")
    if "soup" in info:    # several runs' weights averaged with the original
        rest = round(1 - sum(part["alpha"] for part in info["soup"]), 3)   # the parts' α are stored rounded
        bits.append(" + ".join([f"{part['alpha']:g} × {part['run']}" for part in info["soup"]]
                               + [f"{rest:g} × the original"]))
    return ", ".join(bits) or "—"


def _sha(info: dict) -> str:
    return f"`{info['sha256'][:12]}`" if info.get("sha256") else "—"


def conditions_chart(path: Path, groups: list[dict], title: str) -> Path:
    """DR, SmAP and KR by layers for each distance × clutter condition (the paper's figures)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = sorted({(g["distance"], g["clutter"]) for g in groups})
    layers = sorted({int(g["layers"]) for g in groups})
    by = {(int(g["layers"]), g["distance"], g["clutter"]): g for g in groups}
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.3))
    width = 0.8 / max(1, len(conds))
    for ax, key in zip(axes, ("dr", "smap", "kr")):
        for i, (d, c) in enumerate(conds):
            xs = [j + (i - (len(conds) - 1) / 2) * width for j in range(len(layers))]
            vals = [(by.get((n, d, c)) or {}).get(key) or 0.0 for n in layers]
            ax.bar(xs, vals, width, label=f"{d}, {c}", hatch="//" if c == "cluttered" else None,
                   color="#3b75af" if d == "2m" else "#e1812c", edgecolor="white")
        ax.set_xticks(range(len(layers)), layer_labels(layers))
        ax.set_ylim(0, 1.05)
        ax.set_title({"dr": "detection rate DR", "smap": "SmAP", "kr": "keypoint recall KR"}[key], fontsize=9)
    axes[0].legend(fontsize=7)
    return save_figure(fig, path, title)


def comparison_chart(path: Path, comparison: dict) -> Path:
    """DR and SmAP of each enhancer by layers, the paper's values as black ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(comparison)
    layers = sorted({int(n) for r in comparison.values() for n in r["by_layers"]})
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.9))
    width = 0.8 / max(1, len(labels))
    top = max([1.0] + [g.get("dr") or 0.0 for r in comparison.values() for g in r["by_layers"].values()])
    for ax, (key, idx) in zip(axes, (("dr", 0), ("smap", 1))):
        for i, label in enumerate(labels):
            xs = [j + (i - (len(labels) - 1) / 2) * width for j in range(len(layers))]
            vals = [comparison[label]["by_layers"].get(str(n), {}).get(key) or 0.0 for n in layers]
            ax.bar(xs, vals, width, label=label)
            ref = paper.POSE.get(COMPARISON[label][1] or "", {})
            for x, n in zip(xs, layers):
                if n in ref:
                    ax.plot([x - width / 2, x + width / 2], [ref[n][idx]] * 2, color="black", lw=2)
        ax.set_xticks(range(len(layers)), layer_labels(layers))
        ax.set_ylim(0, 1.05 * top)   # a film network finds more parts than the reference: DR above 1
        ax.set_title(f"{'detection rate DR' if key == 'dr' else 'SmAP'} (black: the paper's)", fontsize=9)
    # below both panels, where it covers no bar
    axes[0].legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    return save_figure(fig, path)


def write_report(out: Path, results: dict) -> Path:
    """OUT/report.md and its figures from results.json's content."""

    cfg = results["config"]
    comp, abl, priv = results["comparison"], results["ablation"], results.get("privacy")
    any_eval = next(iter(comp.values()), None) or next(iter(abl.values()), None)
    ecfg = any_eval["config"] if any_eval else {}
    setting = (f"openpose backend at {ecfg.get('net_resolution', format_resolution(DEFAULT_NET_RESOLUTION))}, keypoint threshold "
               f"{fmt(ecfg.get('threshold_relative'), 4)} × the longer side (the paper's 10 px at 256), "
               f"film simulator seed {cfg['seed']}, "
               + (f"all photos of `{cfg['data']}`" if cfg["split"] == "all"
                  else f"photos of the {cfg['split']} split of `{cfg['data']}`"))
    lines = ["# shadowpose reproduction of Xia et al., \"Privacy-Preserving Pose Estimation for HRI\"", ""]
    if results["smoke_run"]:
        lines += ["> **SMOKE RUN (`--quick`)**: a few photos only. The numbers check that every step works; "
                  "they are too noisy to compare with the paper. Run without `--quick` for the real tables.", ""]
    n_pairs = None
    if any_eval:
        n_pairs = sum(g["n_images"] for g in any_eval["by_layers"].values()) if "n_images" in \
            next(iter(any_eval["by_layers"].values())) else None
    lines += [f"shadowpose {results['shadowpose_version']}; {setting}; pairs in `{results['pairs']}`"
              + (f" ({n_pairs} film images)" if n_pairs else "") + f"; {results['minutes']} min in all.", ""]

    lines += ["## Shadow Ratio (privacy by image quality)", "",
              "SSEQ (lower = better quality) of the clear and film images and SR = (SSEQ_film − SSEQ_clear) / "
              "SSEQ_clear. The paper measured real film on its own camera; here the film is simulated.", "",
              "| layers | distance | images | SSEQ clear | SSEQ film | SR | paper SSEQ clear | paper SSEQ film | "
              "paper SR |",
              "|---|---|---|---|---|---|---|---|---|"]
    for n, by_dist in results.get("sseq", {}).items():
        k = int(n)
        g = by_dist.get("2m")
        if g:
            lines.append(f"| {n} | 2m | {g['images']} | {fmt(g['sseq_clear'], 2)} | {fmt(g['sseq_film'], 2)} | "
                         f"{fmt(g['sr'])} | {fmt(paper.SSEQ_CLEAR.get(k), 2)} | {fmt(paper.SSEQ_SHADOW.get(k), 2)} | "
                         f"{fmt(paper.SHADOW_RATIO.get(k))} |")
    lines += ["", "At 2 m only: the flat padding of the 4 m canvas changes SSEQ by itself (its values are in "
              "results.json).", ""]
    if any(g.get("sr") is not None and g["sr"] <= 0 for d in results.get("sseq", {}).values() for g in d.values()):
        lines += ["> SR ≤ 0: SSEQ rates the clear images no better than their film versions. This happens "
                  "with heavily compressed photos or video frames, whose block artefacts the film's blur "
                  "hides; SR then says nothing about the film (docs/PRIVACY.md).", ""]

    lines += ["## Pose accuracy by distance and background", "",
              "Keypoints of the same estimator on the clear image (N_c) and on the enhanced twin (N_e), of "
              "which N_te lie within the threshold of the same person's part: DR = N_e / N_c, SmAP = "
              "N_te / N_e (the paper's) and KR = N_te / N_c (keypoint recall, this project's). 4 m = the "
              "scene shrunk to half size on a padded canvas; "
              "clutter = edge density outside the person boxes above the photos' median (see "
              "`pairs/clutter.json`).", ""]
    for label in ("film", "default"):
        if label not in comp:
            continue
        r = comp[label]
        lines += [f"### {label} ({'the film image itself' if label == 'film' else 'the default enhancer'})", "",
                  "| layers | distance | background | images | DR | SmAP | KR |", "|---|---|---|---|---|---|---|"]
        for g in r["groups"]:
            lines.append(f"| {g['layers']} | {g['distance']} | {g['clutter']} | {g.get('n_images', '—')} | "
                         f"{fmt(g['dr'])} | {fmt(g['smap'])} | {fmt(g['kr'])} |")
        png = f"conditions_{label}.png"
        conditions_chart(out / png, r["groups"], f"{label}: by layers, distance and background")
        lines += ["", f"![{label} by conditions]({png})", ""]

    lines += ["## Enhancers beside the paper's", "",
              "All conditions together. Paper: DR / SmAP as reported (2 and 3 layers). Budget: CPU minutes "
              "of training on this project's 2-core machine.", "",
              "| enhancer | weights | budget | layers | DR | SmAP | KR | paper DR | paper SmAP |",
              "|---|---|---|---|---|---|---|---|---|"]
    for label, r in comp.items():
        ref = paper.POSE.get(COMPARISON[label][1] or "", {})
        info = r.get("pose") or r["enhancer"]   # a film network's rows: its weights, no enhancer's
        for n, g in r["by_layers"].items():
            p = ref.get(int(n), (None, None))
            lines.append(f"| {label} | {_sha(info)} | {_budget(info)} | {n} | {fmt(g['dr'])} | "
                         f"{fmt(g['smap'])} | {fmt(g['kr'])} | {fmt(p[0])} | {fmt(p[1])} |")
    if comp:
        comparison_chart(out / "comparison.png", comp)
        lines += ["", "![enhancers beside the paper](comparison.png)", ""]

    lines += ["## Loss ablation (the default architecture, equal wall-clock budgets)", "",
              "The paper found removing the perceptual loss hurts most.", "",
              "| losses | weights | budget | layers | DR | SmAP | KR |", "|---|---|---|---|---|---|---|"]
    for label, r in abl.items():
        for n, g in r["by_layers"].items():
            lines.append(f"| {label} | {_sha(r['enhancer'])} | {_budget(r['enhancer'])} | {n} | {fmt(g['dr'])} | "
                         f"{fmt(g['smap'])} | {fmt(g['kr'])} |")
    lines += [""]

    if priv:
        kinds = priv["kinds"]
        lines += ["## Privacy audit", "",
                  f"Faces found by MediaPipe face detection in the clear images and found again (IoU ≥ "
                  f"{priv['config']['min_iou']}) in the film image, the default enhancer's output and each attack's "
                  f"reconstruction (attacks: {', '.join(f'`{a}`' for a in priv['config']['attacks'])}); privacy "
                  f"kept = 1 − the highest rate; margin = the best attack's PSNR minus the enhanced image's "
                  f"(positive: the attacker recovers more than the pose pipeline needs). Details: "
                  f"`privacy/audit.md`.", "",
                  "| layers | faces | " + " | ".join(f"face rate {k}" for k in kinds) + " | privacy kept | "
                  + " | ".join(f"PSNR {k}" for k in kinds) + " | margin (dB) |",
                  "|---|---|" + "---|" * (2 * len(kinds) + 2)]
        for n, g in priv["by_layers"].items():
            margin = (g.get("privacy_margin") or {}).get("psnr_db")
            lines.append(f"| {n} | {g['faces_clear']} | " + " | ".join(fmt(g['kinds'][k]['face_rate']) for k in kinds)
                         + f" | {fmt(g['privacy_kept'])} | "
                         + " | ".join(fmt(g['kinds'][k]['psnr'], 2) for k in kinds)
                         + f" | {fmt(margin, 2, signed=True)} |")
        if not found_clear_faces(priv["by_layers"]):
            lines += ["", f"> {NO_FACES_NOTE}"]
        face_chart(out / "face_detection.png", {"kinds": kinds, "by_layers": priv["by_layers"]})
        lines += ["", "![face detectability](face_detection.png)", ""]
    if results.get("calibration"):
        lines += ["## Calibration check", "",
                  "`shadowpose calibrate` on each layer count's 2 m film images (no clear twin used): the "
                  "equivalent number of layers it estimates. The simulator's calibration was made from the COCO "
                  "test split's photos at film seed 0, so on those this check is circular; on other scenes it "
                  "shows how far the estimate can be off (docs/PRIVACY.md).", "",
                  "| true layers | estimated | from SR | from contrast | from veil | SR measured |",
                  "|---|---|---|---|---|---|"]
        for n, c in results["calibration"].items():
            b = c["by_statistic"]
            lines.append(f"| {n} | {fmt(c['layers'], 2)} | {fmt(b['sr'], 2)} | {fmt(b['contrast'], 2)} | "
                         f"{fmt(b['veil'], 2)} | {fmt(c['sr_measured'])} |")
        lines += [""]
    if results["skipped"]:
        lines += ["## Not run", ""] + [f"- {k}: {v}" for k, v in results["skipped"].items()] + [""]
    path = out / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")
    return path


def main_summary(results: dict) -> str:
    """A few lines for the terminal."""
    out = []
    for label, r in results["comparison"].items():
        kr = " ".join(f"{fmt(g['kr'])}" for g in r["by_layers"].values())
        out.append(f"{label:12s} KR by layers {kr}")
    return "\n".join(out)

