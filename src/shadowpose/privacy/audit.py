"""``shadowpose privacy-audit``: how much of a face does the film keep hidden, once enhanced or attacked?

For every clear image of a pair folder and each of its film twins, the audit compares with
the clear image:

- ``shadow``: the film image itself (what the covered camera records);
- ``enhanced``: the film image after the pose pipeline's enhancer (what the pipeline sees);
- one row per attack: ``wiener`` (:func:`shadowpose.privacy.attacks.wiener_attack`, a white-box
  adversary that knows the simulator and the number of layers) or any enhancer spec
  ``NAME[:WEIGHTS]`` — for instance ``attacker``, the shipped network trained for image
  fidelity rather than pose (a learned reconstruction attacker, see docs/PRIVACY.md). The
  default is both, :func:`default_attacks`.

Measured per image kind and number of layers: the **face detection rate** (the share of the
faces MediaPipe finds in the clear images that it finds again, IoU ≥ 0.3), and PSNR / SSIM
against the clear image. The **privacy kept** at a layer count is 1 − the highest face
detection rate over the film image, the enhanced image and every attack: the share of faces
that no tested adversary made detectable again; it is stated only from at least
:data:`MIN_CLEAR_FACES` faces in the clear images (the rates are shown either way). The
**privacy margin** is how far the best attack (by PSNR) gets beyond the enhanced image:
positive when an adversary recovers more than the pose pipeline needs. A face detector
finding a face is the first step of identifying someone, not identification itself, so this
is an upper bound on the privacy the film keeps against these adversaries, not a guarantee.

Per-image results are cached in ``OUT_DIR/cache`` (a killed audit resumes); the audit writes
audit.json, audit.md, per_image.csv and face_detection.png — numbers and bars, never an image
of a person.
"""

from __future__ import annotations

import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import __version__
from ..data import PairFolder
from ..errors import InputError
from ..io import atomic_path, write_json
from .attacks import ATTACKS, WIENER_K, create_attack, default_attacks
from .faces import Face, FaceDetector, matched_faces

NO_FACES_NOTE = ("The face detector found no face in the clear images (people too small, or not facing the "
                 "camera), so the face rates say nothing about these pairs; PSNR and SSIM still do.")


#: The privacy kept is stated only from this many faces in the clear images at the least: with
#: fewer, one face found again or not moves a rate by more than 0.05.
MIN_CLEAR_FACES = 20


def few_faces_note(by_layers: dict) -> str | None:
    """The note an audit needs when some layer count found faces, but fewer than
    :data:`MIN_CLEAR_FACES`, in its clear images (its privacy kept is not stated)."""
    few = sorted({g["faces_clear"] for g in by_layers.values() if 0 < g["faces_clear"] < MIN_CLEAR_FACES})
    if not few:
        return None
    return (f"The clear images hold {' / '.join(map(str, few))} faces, fewer than {MIN_CLEAR_FACES}: the privacy kept "
            "is not stated from so few (each face moves a rate by 1 / that count); the face rates are "
            "shown, audit more pairs with faces to state it.")


def found_clear_faces(by_layers: dict) -> bool:
    """Whether an audit's clear images held any face (else its face rates are undefined)."""
    return any(g["faces_clear"] for g in by_layers.values())


@dataclass
class AuditConfig:
    """Settings of a privacy audit (recorded in audit.json and in the cache)."""

    enhancer: str = "default"
    attacks: list[str] = field(default_factory=default_attacks)
    wiener_k: float | None = None   # None: the tuned WIENER_K per layer count
    min_face_confidence: float = 0.5
    min_iou: float = 0.3
    layers: list[int] | None = None

    def cache_key(self) -> dict:
        from ..enhance import weights_fingerprint

        k = self.wiener_k if self.wiener_k is not None else {str(n): v for n, v in WIENER_K.items()}
        return {"enhancer": self.enhancer, "attacks": self.attacks, "wiener_k": k,
                "weights_sha256": {s: weights_fingerprint(s) for s in [self.enhancer, *self.attacks]
                                   if s not in ATTACKS},
                "min_face_confidence": self.min_face_confidence}


def _record_check(kinds: list[str]):
    """The check of a cached record (:class:`~shadowpose.io.cache.ResultCache`): a clear image's
    faces, or every image kind's faces, PSNR and SSIM of a twin, of the right types."""
    from typing import Annotated, Optional

    from pydantic import BaseModel, Field

    number = Annotated[float, Field(strict=True)]

    class CachedFace(BaseModel):
        box: Annotated[list[number], Field(min_length=4, max_length=4)]
        score: number

    class Clear(BaseModel):
        faces: list[CachedFace]

    class Kind(Clear):
        psnr: Optional[number]
        ssim: number

    def check(rec: dict) -> None:
        if rec["key"].startswith("clear/"):
            Clear.model_validate(rec)
        else:   # attack specs may be any text (paths), so not field names of a model
            for kind in kinds:
                Kind.model_validate(rec[kind])

    return check


def _faces_json(faces: list[Face]) -> list:
    return [{"box": np.round(f.box, 1).tolist(), "score": round(f.score, 4)} for f in faces]


def _faces_from_json(doc: list) -> list[Face]:
    return [Face(np.asarray(d["box"], np.float64), d["score"]) for d in doc]


def privacy_audit(pair_dir: str | os.PathLike, out_dir: str | os.PathLike, cfg: AuditConfig | None = None,
                  progress: bool = True) -> dict:
    """Audit a pair folder (see the module docstring); writes OUT_DIR and returns audit.json's content."""
    cfg = cfg or AuditConfig()
    from ..enhance import create_enhancer
    from ..io.cache import ResultCache, file_sha256
    from ..io.files import json_safe, resolved
    from ..metrics.quality import SSIM_WINDOW, psnr, ssim

    folder = PairFolder(pair_dir, layers=cfg.layers)
    if not cfg.attacks:
        raise InputError("privacy-audit: no attack given (use --attack wiener and/or --attack NAME:WEIGHTS)")
    kinds = ["shadow", "enhanced", *cfg.attacks]
    if len(set(kinds)) != len(kinds):
        raise InputError(f"privacy-audit: an attack is named twice or clashes with shadow/enhanced: {cfg.attacks}")
    enhancer = create_enhancer(cfg.enhancer)
    attackers = {a: create_attack(a, cfg.wiener_k) for a in cfg.attacks}
    detector = FaceDetector(cfg.min_face_confidence)
    out = Path(out_dir)
    key = {**cfg.cache_key(), "pairs": str(resolved(folder.root)), "pairs_meta_sha256": file_sha256(folder.root / "meta.csv")}
    cache = ResultCache(out / "cache", key, check=_record_check(kinds))
    pairs = list(folder)
    todo = [p for p in pairs if cache.get(f"twin/{p.layers}/{p.name}") is None]
    try:
        bar = tqdm(total=len(pairs), initial=len(pairs) - len(todo), desc="privacy audit", unit="pair",
                   disable=not progress or None, file=sys.stderr)
        for pair in todo:
            clear, shadow = pair.load()
            if min(clear.shape[:2]) < SSIM_WINDOW:
                raise InputError(f"{pair.clear_path}: {clear.shape[1]}x{clear.shape[0]} is too small to compare "
                                 f"(SSIM needs at least {SSIM_WINDOW}x{SSIM_WINDOW})")
            crec = cache.get(f"clear/{pair.name}")
            if crec is None:
                crec = cache.put(f"clear/{pair.name}", {"faces": _faces_json(detector.detect(clear))})
            images = {"shadow": shadow, "enhanced": enhancer.enhance(shadow)}
            for name, attacker in attackers.items():
                images[name] = attacker.attack(shadow, pair.layers)
            rec = {}
            for name, img in images.items():
                if img.shape != clear.shape:
                    raise InputError(f"{name} changed the size of {pair.shadow_path}")
                rec[name] = {"faces": _faces_json(detector.detect(img)),
                             "psnr": json_safe(psnr(clear, img)), "ssim": ssim(clear, img)}
            cache.put(f"twin/{pair.layers}/{pair.name}", rec)
            bar.update(1)
        bar.close()
    finally:
        cache.close()
        detector.close()

    rows = []
    for pair in pairs:
        clear_faces = _faces_from_json(cache.get(f"clear/{pair.name}")["faces"])
        trec = cache.get(f"twin/{pair.layers}/{pair.name}")
        row = {"name": pair.name, "layers": pair.layers, "faces_clear": len(clear_faces)}
        for kind in kinds:
            r = trec[kind]
            row[f"faces_found_{kind}"] = matched_faces(clear_faces, _faces_from_json(r["faces"]), cfg.min_iou)
            row[f"psnr_{kind}"], row[f"ssim_{kind}"] = r["psnr"], r["ssim"]
        rows.append(row)
    audit = {
        "shadowpose_version": __version__,
        "pair_dir": str(folder.root),
        "config": asdict(cfg),
        "face_detector": "MediaPipe BlazeFace full range (mediapipe 0.10.21)",
        "n_pairs": len(pairs),
        "kinds": kinds,
        "by_layers": {str(n): summarize([r for r in rows if r["layers"] == n], kinds) for n in folder.layers},
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "audit.json", audit, indent=1)
    write_audit_report(out, audit, rows)
    return audit


def summarize(rows: list[dict], kinds: list[str]) -> dict:
    """Face detection rates, mean PSNR/SSIM per image kind, and the privacy kept, over ``rows``."""
    faces = sum(r["faces_clear"] for r in rows)
    out: dict = {"pairs": len(rows), "images_with_faces": sum(r["faces_clear"] > 0 for r in rows),
                 "faces_clear": faces, "kinds": {}}
    for kind in kinds:
        found = sum(r[f"faces_found_{kind}"] for r in rows)
        ps = [r[f"psnr_{kind}"] for r in rows if r[f"psnr_{kind}"] is not None]
        out["kinds"][kind] = {"faces_found": found, "face_rate": found / faces if faces else None,
                              "psnr": float(np.mean(ps)) if ps else None,
                              "ssim": float(np.mean([r[f"ssim_{kind}"] for r in rows])) if rows else None}
    rates = [k["face_rate"] for k in out["kinds"].values() if k["face_rate"] is not None]
    out["privacy_kept"] = 1.0 - max(rates) if rates and faces >= MIN_CLEAR_FACES else None
    attacks = [k for k in kinds if k not in ("shadow", "enhanced")]
    if attacks:
        best = max(attacks, key=lambda k: out["kinds"][k]["psnr"] or -1.0)
        out["best_attack_by_psnr"] = best
        out["privacy_margin"] = privacy_margin(out["kinds"]["enhanced"], out["kinds"][best])
    return out


def privacy_margin(enhanced: dict, attack: dict) -> dict:
    """How far an attacker's reconstruction gets beyond what the pose pipeline outputs: the
    attack's PSNR (dB), SSIM and face detection rate minus the enhanced image's. Positive: the
    attacker recovers more than the pipeline needs, so the film, not the enhancer, bounds
    privacy; negative: the pipeline's own output is the weakest point."""
    def diff(key):
        a, e = attack.get(key), enhanced.get(key)
        return a - e if a is not None and e is not None else None

    return {"psnr_db": diff("psnr"), "ssim": diff("ssim"), "face_rate": diff("face_rate")}


def _wiener_k_text(k: float | None) -> str:
    if k is not None:
        return f"{k:g}"
    return "tuned per layer count: " + ", ".join(f"{v:g} at {n}" for n, v in WIENER_K.items())


def write_audit_report(out: Path, audit: dict, rows: list[dict]) -> Path:
    """audit.md, per_image.csv and face_detection.png in ``out``."""
    from ..io.reports import fmt, write_csv

    write_csv(out / "per_image.csv", rows)
    cfg, kinds = audit["config"], audit["kinds"]
    lines = [
        "# Privacy audit", "",
        f"Pairs: `{audit['pair_dir']}` ({audit['n_pairs']} film images); enhancer `{cfg['enhancer']}`; "
        f"attacks {', '.join(f'`{a}`' for a in cfg['attacks'])} (Wiener K = {_wiener_k_text(cfg['wiener_k'])}); "
        f"faces by {audit['face_detector']}, confidence ≥ {cfg['min_face_confidence']}, "
        f"a clear face counts as found again at IoU ≥ {cfg['min_iou']}. shadowpose {audit['shadowpose_version']}.",
        "",
        "Face detection rate = faces found again / faces found in the clear images. Privacy kept = 1 − the "
        "highest rate over the film image, the enhanced image and the attacks. A detected face is the first "
        "step of identification, not identification itself.", "",
        "| layers | clear images with faces | faces (clear) | " + " | ".join(f"face rate {k}" for k in kinds)
        + " | privacy kept |",
        "|---|---|---|" + "---|" * len(kinds) + "---|",
    ]
    for n, g in audit["by_layers"].items():
        lines.append(f"| {n} | {g['images_with_faces']} | {g['faces_clear']} | "
                     + " | ".join(fmt(g["kinds"][k]["face_rate"]) for k in kinds) + f" | {fmt(g['privacy_kept'])} |")
    if not found_clear_faces(audit["by_layers"]):
        lines += ["", f"> {NO_FACES_NOTE}"]
    few = few_faces_note(audit["by_layers"])
    if few:
        lines += ["", f"> {few}"]
    lines += ["", "Fidelity to the clear image (mean over images):", "",
              "| layers | " + " | ".join(f"PSNR {k} (dB)" for k in kinds) + " | "
              + " | ".join(f"SSIM {k}" for k in kinds) + " |",
              "|---|" + "---|" * (2 * len(kinds))]
    for n, g in audit["by_layers"].items():
        lines.append(f"| {n} | " + " | ".join(fmt(g["kinds"][k]["psnr"], 2) for k in kinds) + " | "
                     + " | ".join(fmt(g["kinds"][k]["ssim"]) for k in kinds) + " |")
    if any("privacy_margin" in g for g in audit["by_layers"].values()):
        lines += ["", "Privacy margin: the attack with the highest PSNR minus the enhanced image (what the pose "
                  "pipeline outputs). Positive = the attacker recovers more than the pipeline needs.", "",
                  "| layers | attack | PSNR margin (dB) | SSIM margin | face rate margin |", "|---|---|---|---|---|"]
        for n, g in audit["by_layers"].items():
            m = g.get("privacy_margin")
            if m:
                lines.append(f"| {n} | `{g['best_attack_by_psnr']}` | {fmt(m['psnr_db'], 2, signed=True)} | "
                             f"{fmt(m['ssim'], 3, signed=True)} | {fmt(m['face_rate'], 3, signed=True)} |")
    lines += ["", "![face detection rate by layers](face_detection.png)", ""]
    face_chart(out / "face_detection.png", audit)
    path = out / "audit.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")
    return path


def face_chart(path: Path, audit: dict) -> Path:
    """Grouped bars: the face detection rate of each image kind by layers."""
    import matplotlib

    from ..io.reports import layer_labels, save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds, layers = audit["kinds"], list(audit["by_layers"])
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(layers), 3.2))
    width = 0.8 / len(kinds)
    for i, kind in enumerate(kinds):
        vals = [audit["by_layers"][n]["kinds"][kind]["face_rate"] or 0.0 for n in layers]
        xs = [j + (i - (len(kinds) - 1) / 2) * width for j in range(len(layers))]
        ax.bar(xs, vals, width, label=kind)
        for x, v in zip(xs, vals):
            ax.text(x, v + 0.01, f"{v:.2f}", ha="center", fontsize=6)
    ax.set_xticks(range(len(layers)), layer_labels(layers))
    ax.set_ylim(0, 1.25)
    ax.set_ylabel("faces found again / clear")
    ax.legend(fontsize=7, ncol=len(kinds), loc="upper center", frameon=False)
    ax.set_title("face detectability (MediaPipe BlazeFace)", fontsize=9)
    return save_figure(fig, path)
