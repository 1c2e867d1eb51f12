"""How long `shadowpose adapt` takes to refuse each bad input (issue 41: up to 40.9 s, the footage read first).

Usage (nothing else running: each case is a fresh process, the interpreter's start included):
    .venv/bin/python benchmarks/pose/adapt_refusals.py [--out bench_out/adapt_refusals]
        [--video ../shared/data/videos/indoor_walk_1person.mp4] [--coco ../shared/data/coco_person]

The footage is the video through 2 layers of film (``shadowpose simulate``, made once in OUT);
the labels files are COCO keypoints files written in OUT from --coco's annotations (their photos
through the film). Each case runs ``shadowpose adapt …`` as a user would and is timed from the
process's start to its exit; it must exit 2 with one line on standard error. Prints a Markdown
table (case, seconds, the line) and writes OUT/adapt_refusals.json. The target: every refusal
under 3 s.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHADOWPOSE = [sys.executable, "-m", "shadowpose.cli"]


def covered_video(video: Path, out: Path) -> Path:
    target = out / "covered.mp4"
    if not target.exists():
        subprocess.run([*SHADOWPOSE, "simulate", str(video), "--layers", "2", "--out", str(target), "-q"], check=True)
    return target


def labels_files(coco: Path, out: Path, footage_frames: Path) -> dict[str, Path]:
    """COCO keypoints files for the label cases: too few frames, absent images, footage frames."""
    from shadowpose.film import simulate
    from shadowpose.io import load_image, write_image

    doc = json.loads((coco / "person_keypoints.json").read_text())
    by_image: dict[int, list] = {}
    for a in doc["annotations"]:
        if a.get("num_keypoints", 0) >= 6:
            by_image.setdefault(a["image_id"], []).append(a)
    images = [im for im in doc["images"] if im["id"] in by_image][:3]
    folder = out / "labelled"
    (folder / "images").mkdir(parents=True, exist_ok=True)
    for k, im in enumerate(images):
        covered = simulate(load_image(coco / "images" / im["file_name"]), 2, rng=k)
        write_image(folder / "images" / im["file_name"], covered)

    def write(name: str, listed: list[dict]) -> Path:
        path = out / name
        path.write_text(json.dumps({"images": listed, "categories": doc.get("categories", []),
                                    "annotations": [a for im in listed for a in by_image.get(im["id"], [])]}))
        return path

    files = {"few": write("labelled/few.json", images)}
    files["absent"] = write("labelled/absent.json", [{**im, "file_name": "not_there_" + im["file_name"]}
                                                   for im in images])
    frame = sorted(footage_frames.iterdir())[0]
    files["footage"] = write(f"{footage_frames.name}/labels.json",
                             [{**images[0], "file_name": frame.name}])
    return files


def footage_folder(video: Path, out: Path, n: int = 40) -> Path:
    """The first ``n`` covered frames as PNG files (the labels-list-footage case)."""
    import cv2

    folder = out / "frames"
    if not folder.exists():
        folder.mkdir(parents=True)
        cap = cv2.VideoCapture(str(video))
        for i in range(n):
            ok, bgr = cap.read()
            if not ok:
                break
            cv2.imwrite(str(folder / f"f{i:03d}.png"), bgr)
        cap.release()
    return folder


def cases(out: Path, footage: Path, frames: Path, labels: dict[str, Path]) -> dict[str, list[str]]:
    weights = str(out / "w.safetensors")
    common = [str(footage), "--out", weights]
    corrupt = out / "corrupt_clear"
    corrupt.mkdir(exist_ok=True)
    for i in range(10):
        (corrupt / f"c{i}.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    clear = out / "clear_photos"   # footage that is not covered: the bundled clear photos, enlarged
    tiny = out / "tiny"
    if not clear.exists():
        from shadowpose.io import write_image
        from shadowpose.assets import bundled_photos

        clear.mkdir()
        tiny.mkdir()
        rng = np.random.default_rng(0)
        photos = bundled_photos()
        for i in range(40):
            write_image(clear / f"c{i:02d}.png", photos[i % len(photos)][(i % 5) * 8:, (i % 7) * 8:])
        for i in range(24):
            write_image(tiny / f"t{i:02d}.png", rng.integers(0, 256, (8, 8, 3), dtype=np.uint8))
    return {
        "--minutes 0": [*common, "--minutes", "0"],
        "--minutes -5": [*common, "--minutes", "-5"],
        "--minutes nan": [*common, "--minutes", "nan"],
        "--minutes 1e9": [*common, "--minutes", "1e9"],
        "footage not there": [str(out / "no_such.mp4"), "--out", weights],
        "--labels not there": [*common, "--labels", str(out / "no_such.json")],
        "--labels naming absent images": [*common, "--labels", str(labels["absent"])],
        "--labels with 3 labelled frames": [*common, "--labels", str(labels["few"])],
        "--labels listing footage frames": [str(frames), "--out", weights, "--labels", str(labels["footage"])],
        "--clear photos all corrupt": [*common, "--clear", str(corrupt)],
        "footage of clear photos (no film)": [str(clear), "--out", weights],
        "footage of 24 random 8x8 images": [str(tiny), "--out", weights],
        "--out over an existing text file": [*common, "--out", str(_text(out / "notes.safetensors"))],
        "--out and --figure at one path": [*common, "--figure", weights.replace(".safetensors", ".png"),
                                           "--out", weights.replace(".safetensors", ".png")],
    }


def _text(path: Path) -> Path:
    path.write_text("my notes\n")
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bench_out/adapt_refusals")
    ap.add_argument("--video", default="../shared/data/videos/indoor_walk_1person.mp4")
    ap.add_argument("--coco", default="../shared/data/coco_person")
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    footage = covered_video(Path(args.video), out)
    frames = footage_folder(footage, out)
    labels = labels_files(Path(args.coco), out, frames)
    rows = []
    for name, argv in cases(out, footage, frames, labels).items():
        t0 = time.perf_counter()
        done = subprocess.run([*SHADOWPOSE, "adapt", *argv, "-q"], capture_output=True, text=True, timeout=600,
                              cwd=REPO)
        seconds = time.perf_counter() - t0
        lines = done.stderr.strip().splitlines()
        rows.append({"case": name, "seconds": round(seconds, 2), "exit": done.returncode,
                     "one_line": len(lines) == 1 and "Traceback" not in done.stderr,
                     "line": lines[-1] if lines else ""})
        print(f"{name}: {seconds:.2f} s, exit {done.returncode}", file=sys.stderr)
    (out / "adapt_refusals.json").write_text(json.dumps(rows, indent=1))
    print("| case | refused after (s) | exit | the line |\n|---|---|---|---|")
    for r in rows:
        line = r["line"].replace("|", "\\|")
        print(f"| {r['case']} | {r['seconds']:.2f} | {r['exit']}{'' if r['one_line'] else ' (not one line)'} | {line} |")
    worst = max(r["seconds"] for r in rows)
    ok = all(r["exit"] == 2 and r["one_line"] for r in rows) and worst < 3.0
    print(f"\nslowest refusal {worst:.2f} s; {'all' if ok else 'NOT all'} one line, exit 2, under 3 s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
