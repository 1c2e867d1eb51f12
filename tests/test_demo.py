"""`shadowpose demo`: the product first — the film network's result, the layers, the covered
clip through `run` — checked in the files it writes (issue 38), not in its pixels' beauty."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import procs

DEMO_FILES = ["clear_keypoints.json", "clip.jsonl", "clip_skeletons.gif", "covered_clip.mp4", "demo.png",
              "layers.png", "paper_keypoints.json", "shadowpose_keypoints.json", "summary.json"]


def check_demo_output(folder: Path, stdout: str) -> dict:
    """What a newcomer is shown, read back from ``folder`` and the demo's ``stdout``; returns summary.json."""
    import jsonschema
    from PIL import Image, ImageSequence

    from shadowpose.stream.pipeline import RUN_BACKEND, SCHEMA_PATH

    assert sorted(p.name for p in folder.iterdir()) == DEMO_FILES
    summary = json.loads((folder / "summary.json").read_text())
    photo = summary["photo"]
    # the product is shown first: after the clear photo and the film image, the film network's
    # skeletons (on the film image, then alone), the paper's pipeline last, as the comparison
    assert photo["main_panels"] == ["clear", "film", "shadowpose", "shadowpose_kept", "paper"]
    assert photo["methods"]["shadowpose"] == RUN_BACKEND and "openpose" in photo["methods"]["paper"]
    assert sorted(photo["scores"]) == ["1", "2", "3"] and photo["main_layers"] == 2
    for by_method in photo["scores"].values():
        assert sorted(by_method) == ["paper", "shadowpose"]
        for score in by_method.values():
            assert 0 <= score["kr"] <= 1 and 0 <= score["pck"] <= 1 and score["keypoints"] > 0
    assert photo["reference_keypoints"] >= 5
    for name in ("demo.png", "layers.png"):
        with Image.open(folder / name) as im:
            assert im.format == "PNG" and im.width > 800

    # the clip: every frame a valid record, two people with two steady ids
    validate = jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text())).validate
    records = [json.loads(line) for line in (folder / "clip.jsonl").read_text().splitlines()]
    assert len(records) == summary["clip"]["frames"] == 40
    for r in records:
        validate(r)
    two = [r for r in records if sorted(p["id"] for p in r["people"]) == [1, 2]]
    assert len(two) >= 0.9 * len(records), [[p["id"] for p in r["people"]] for r in records]
    assert summary["clip"]["ids"][:2] == [1, 2]

    # the animation keeps only keypoints: a blank canvas with a few coloured lines, one frame per record
    with Image.open(folder / "clip_skeletons.gif") as gif:
        frames = np.stack([np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)])
    assert len(frames) == len(records)
    drawn = (frames.max(axis=-1) > 0).mean(axis=(1, 2))
    assert (drawn > 0.005).all() and (drawn < 0.15).all(), drawn   # skeletons, never an image

    # the terminal: run's summary line, then two lines — what was shown; the files and the live viewer
    lines = stdout.strip().splitlines()
    assert len(lines) == 3, stdout
    assert lines[0].startswith("shadowpose run: 40 frames")
    assert lines[1].startswith("shown:") and "KR" in lines[1] and "paper's pipeline" in lines[1]
    assert lines[2].startswith("files:") and "demo.png" in lines[2] and "--serve" in lines[2]
    return summary


def test_the_demo_shows_the_product_first(tmp_path, openpose_model_path):
    proc = procs.run([sys.executable, "-m", "shadowpose.cli", "demo", "--out", tmp_path / "demo"],
                     capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    check_demo_output(tmp_path / "demo", proc.stdout)


def test_the_demo_clip_is_two_people_walking_to_the_middle_and_back(astronaut):
    from shadowpose.demo.clip import CLIP_FRAMES, CLIP_SIZE, clip_frames

    frames = clip_frames(astronaut)
    assert len(frames) == CLIP_FRAMES and frames[0].shape == (CLIP_SIZE[1], CLIP_SIZE[0], 3)

    def people_columns(frame):   # the columns that are not the wall (the middle column is always wall)
        wall = frame[:, [frame.shape[1] // 2]].astype(int)
        return np.flatnonzero(np.abs(frame.astype(int) - wall).sum(axis=(0, 2)) > 0)

    start, middle = people_columns(frames[0]), people_columns(frames[CLIP_FRAMES // 2])
    assert start.min() < middle.min() and start.max() > middle.max()          # closer at half time
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() < np.abs(frames[0].astype(int) - frames[CLIP_FRAMES // 2]).mean()
