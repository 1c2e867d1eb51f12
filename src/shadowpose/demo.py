"""``shadowpose demo``: the main job on a packaged photo, with nothing to download but the model.

Until the enhancement network lands, the demo runs pose estimation on scikit-image's
``astronaut`` photo (public domain, NASA; shipped inside scikit-image) and writes the
annotated picture and the keypoints (OpenPose JSON) into the output folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .io import write_image
from .pose.draw import draw_people
from .pose.formats import openpose_json_name, write_openpose_json
from .pose.keypoints import COCO18_NAMES


def demo_image():
    """scikit-image's astronaut photo: 512x512 RGB uint8, one person (Eileen Collins)."""
    from skimage import data

    return data.astronaut()


def run_demo(out: Path, backend_args: argparse.Namespace) -> dict[str, Path]:
    from .cli import _make_estimator

    rgb = demo_image()
    estimator = _make_estimator(backend_args)
    people = estimator.predict(rgb)
    out.mkdir(parents=True, exist_ok=True)
    written = {
        "annotated": write_image(out / "astronaut_pose.png", draw_people(rgb, people)),
        "keypoints": write_openpose_json(out / openpose_json_name("astronaut.png"), people),
    }
    print(f"shadowpose demo ({estimator.name} backend) on scikit-image's astronaut photo "
          f"({rgb.shape[1]}x{rgb.shape[0]}): {len(people)} person(s)")
    for n, p in enumerate(people):
        found = [COCO18_NAMES[i] for i in range(18) if p.present[i]]
        print(f"  person {n}: {p.num_parts}/18 keypoints ({', '.join(found)})")
    print(f"wrote {written['annotated']} and {written['keypoints']}")
    return written
