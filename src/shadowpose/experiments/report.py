"""Reports: Markdown tables, CSV and PNG figures for evaluations."""

from __future__ import annotations

from pathlib import Path

from ..enhance import parse_spec
from ..io import atomic_path
from ..io.reports import fmt, layer_labels, save_figure, write_csv
from . import paper


def paper_pose_numbers(enhancer_spec: str) -> dict | None:
    """The paper's DR/SmAP by layers for the network this enhancer reproduces, if any."""
    name, _ = parse_spec(enhancer_spec)
    key = {"minires": "minires", "minires-ref": "minires", "aodnet": "aodnet", "mbllen": "mbllen"}.get(name)
    return paper.POSE.get(key) if key else None


def bar_chart(path: Path, by_layers: dict, title: str, reference: dict | None = None) -> Path:
    """KR, DR and SmAP by layers as bars (the paper's figures), with the paper's bars if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layers = sorted(by_layers, key=int)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    for ax, (key, label) in zip(axes, (("kr", "keypoint recall KR"), ("dr", "detection rate DR"), ("smap", "SmAP"))):
        vals = [by_layers[n][key] or 0.0 for n in layers]
        x = range(len(layers))
        width = 0.38 if reference else 0.6
        ax.bar([i - (width / 2 if reference else 0) for i in x], vals, width, label="shadowpose", color="#3b75af")
        for i, v in zip(x, vals):
            ax.text(i - (width / 2 if reference else 0), v + 0.01, f"{v:.2f}", ha="center", fontsize=7)
        if reference and key in ("dr", "smap"):
            ref = [reference.get(int(n), (None, None))[0 if key == "dr" else 1] for n in layers]
            ax.bar([i + width / 2 for i in x], [r or 0 for r in ref], width, label="paper", color="#cccccc")
        ax.set_xticks(list(x), layer_labels(layers))
        ax.set_ylim(0, max(1.05, max(vals) + 0.1))
        ax.set_title(label, fontsize=9)
    if reference:
        axes[1].legend(fontsize=7)
    return save_figure(fig, path, title)


def write_evaluation_report(out: Path, metrics: dict, rows: list[dict]) -> Path:
    """report.md, per_image.csv and metrics_by_layers.png in ``out``."""
    cfg = metrics["config"]
    write_csv(out / "per_image.csv", rows)
    ref = paper_pose_numbers(cfg["enhancer"])
    title = f"enhancer {cfg['enhancer']}, {cfg['backend']} backend"
    if metrics["by_layers"]:
        bar_chart(out / "metrics_by_layers.png", metrics["by_layers"], title, ref)

    thr = (f"{cfg['threshold_px']} px" if cfg["threshold_px"] is not None
           else f"{cfg['threshold_relative'] * 256:.0f}/256 of the image's longer side")
    lines = [
        f"# shadowpose evaluation: {title}",
        "",
        f"- pairs: `{metrics['pair_dir']}` ({metrics['n_pairs']} clear/film pairs; film model "
        f"{', '.join(metrics['film_version'] or ['unknown'])})",
        f"- pose estimator: {cfg['backend']}" + (f" at {cfg['net_resolution']}" if cfg["backend"] == "openpose" else ""),
        f"- keypoint match threshold: {thr}",
        f"- shadowpose {metrics['shadowpose_version']}",
        "",
        "KR = N_te/N_c (keypoints of the clear image recovered within the threshold), DR = N_e/N_c, "
        "SmAP = N_te/N_e, summed over all images; people matched one to one (Hungarian).",
        "",
        "## Pose metrics by layers",
        "",
    ]
    has_ap = any("oks_ap_test" in v for v in metrics["by_layers"].values())
    head = "| layers | KR | DR | SmAP | N_c | N_e | N_te |"
    sep = "|---|---|---|---|---|---|---|"
    if has_ap:
        head += " OKS AP clear | OKS AP enhanced | PCK clear | PCK enhanced |"
        sep += "---|---|---|---|"
    if ref:
        head += " paper DR | paper SmAP |"
        sep += "---|---|"
    lines += [head, sep]
    for n, m in sorted(metrics["by_layers"].items(), key=lambda kv: int(kv[0])):
        line = (f"| {n} | {fmt(m['kr'])} | {fmt(m['dr'])} | {fmt(m['smap'])} | {m['n_c']} | {m['n_e']} | {m['n_te']} |")
        if has_ap:
            line += (f" {fmt(m.get('oks_ap_clear'))} | {fmt(m.get('oks_ap_test'))} | {fmt(m.get('pck_clear'))} | "
                     f"{fmt(m.get('pck_test'))} |")
        if ref:
            dr, smap = ref.get(int(n), (None, None))
            line += f" {fmt(dr)} | {fmt(smap)} |"
        lines.append(line)
    o = metrics["overall"]
    lines += ["", f"Overall: KR {fmt(o['kr'])}, DR {fmt(o['dr'])}, SmAP {fmt(o['smap'])} "
                  f"(N_c {o['n_c']}, N_e {o['n_e']}, N_te {o['n_te']}).", "",
              "![KR, DR and SmAP by layers](metrics_by_layers.png)", ""]

    if "sseq_clear" in o or "brisque_clear" in o:
        lines += ["## Image quality by layers", "",
                  "SSEQ and BRISQUE: lower is better quality (0–100). SR = (SSEQ_test − SSEQ_clear) / SSEQ_clear. "
                  "The paper's columns are its clear and film (shadow) images.", ""]
        head = "| layers | PSNR (dB) | SSIM |"
        sep = "|---|---|---|"
        if "sseq_clear" in o:
            head += " SSEQ clear | SSEQ test | SR | paper SSEQ clear | paper SSEQ shadow | paper SR |"
            sep += "---|---|---|---|---|---|"
        if "brisque_clear" in o:
            head += " BRISQUE clear | BRISQUE test |"
            sep += "---|---|"
        lines += [head, sep]
        for n, m in sorted(metrics["by_layers"].items(), key=lambda kv: int(kv[0])):
            line = f"| {n} | {fmt(m.get('psnr'), 2)} | {fmt(m.get('ssim'))} |"
            if "sseq_clear" in o:
                k = int(n)
                line += (f" {fmt(m['sseq_clear'], 2)} | {fmt(m['sseq_test'], 2)} | {fmt(m['sr'])} | "
                         f"{fmt(paper.SSEQ_CLEAR.get(k), 2)} | {fmt(paper.SSEQ_SHADOW.get(k), 2)} | {fmt(paper.SHADOW_RATIO.get(k))} |")
            if "brisque_clear" in o:
                line += f" {fmt(m['brisque_clear'], 2)} | {fmt(m['brisque_test'], 2)} |"
            lines.append(line)
        lines.append("")

    if metrics.get("groups"):
        cols = [c for c in metrics["config"]["group_by"]]
        lines += ["## By " + ", ".join(["layers"] + cols), "",
                  "| layers | " + " | ".join(cols) + " | KR | DR | SmAP | N_c | images |",
                  "|---|" + "---|" * len(cols) + "---|---|---|---|---|"]
        for g in metrics["groups"]:
            lines.append(f"| {g['layers']} | " + " | ".join(str(g[c]) for c in cols)
                         + f" | {fmt(g['kr'])} | {fmt(g['dr'])} | {fmt(g['smap'])} | {g['n_c']} | {g['n_images']} |")
        lines.append("")
    lines += ["Per-image numbers: `per_image.csv`; everything above as JSON: `metrics.json`.", ""]
    path = out / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")
    return path
