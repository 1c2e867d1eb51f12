"""``shadowpose demo``: the main job on a packaged photo, with nothing to download but the pose model.

scikit-image's ``astronaut`` photo (public domain, NASA; shipped inside scikit-image) is
seen through 2 layers of simulated film, enhanced by the default model, and the pose
estimator runs on all three. The demo writes, into the output folder:

- ``demo.png``: clear / film / enhanced side by side with the skeletons, and the
  keypoint recall KR, DR and SmAP of the film and the enhanced image against the clear one;
- ``astronaut_pose.png``: the skeleton on the clear photo;
- ``<clear|film|enhanced>_keypoints.json``: the keypoints (OpenPose JSON).

Without an installed default model the dark-channel-prior enhancer stands in (and the
demo says so).
"""

from __future__ import annotations

from pathlib import Path

from .assets import demo_image  # noqa: F401  (the demo photo; `from shadowpose.demo import demo_image` is documented)
from .io import atomic_path, write_image
from .io.reports import fmt
from .pose.draw import draw_people
from .pose.formats import write_openpose_json

DEMO_LAYERS = 2
DEMO_SEED = 0


def _enhancer():
    from .enhance import create_enhancer, shipped_weights

    if shipped_weights("default") is not None:
        return create_enhancer("default"), "default"
    return create_enhancer("dcp"), "dcp (no default model installed)"


def run_demo(out: Path, backend: str = "openpose", **estimator_options) -> dict[str, Path]:
    """Write the demo's figure and keypoints into ``out`` (see the module docstring);
    ``estimator_options`` go to :func:`shadowpose.pose.create_estimator`."""
    from .film import simulate
    from .pose import create_estimator
    from .metrics.pose import keypoint_threshold, twin_counts

    clear = demo_image()
    film = simulate(clear, DEMO_LAYERS, DEMO_SEED)
    enhancer, enhancer_label = _enhancer()
    enhanced = enhancer.enhance(film)
    estimator = create_estimator(backend, **estimator_options)
    people = {name: estimator.predict(img) for name, img in
              (("clear", clear), ("film", film), ("enhanced", enhanced))}
    thr = keypoint_threshold(clear.shape)
    counts = {k: twin_counts(people["clear"], people[k], thr) for k in ("film", "enhanced")}

    out.mkdir(parents=True, exist_ok=True)
    written = {"annotated": write_image(out / "astronaut_pose.png", draw_people(clear, people["clear"]))}
    for k, ps in people.items():
        written[f"{k}_keypoints"] = write_openpose_json(out / f"{k}_keypoints.json", ps)
    written["figure"] = _figure(out / "demo.png", {"clear": clear, "film": film, "enhanced": enhanced},
                                people, counts, enhancer_label, estimator.name)

    print(f"shadowpose demo: scikit-image's astronaut photo ({clear.shape[1]}x{clear.shape[0]}) through "
          f"{DEMO_LAYERS} layers of simulated film, enhanced by {enhancer_label}, {estimator.name} backend")
    print(f"  keypoints found: clear {sum(p.num_parts for p in people['clear'])}, "
          f"film {sum(p.num_parts for p in people['film'])}, enhanced {sum(p.num_parts for p in people['enhanced'])}")
    for k, c in counts.items():
        print(f"  {k:8s} KR {fmt(c.kr, 2)}  DR {fmt(c.dr, 2)}  SmAP {fmt(c.smap, 2)}")
    print(f"wrote {written['figure']}, {written['annotated']} and the keypoints JSON in {out}/")
    return written


def _figure(path: Path, images: dict, people: dict, counts: dict, enhancer_label: str, backend: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4.6))
    for ax, (name, img) in zip(axes, images.items()):
        ax.imshow(draw_people(img, people[name]))
        ax.set_xticks([])
        ax.set_yticks([])
        n = sum(p.num_parts for p in people[name])
        title = {"clear": "clear (the camera never sees this)", "film": f"{DEMO_LAYERS} layers of film",
                 "enhanced": f"enhanced: {enhancer_label}"}[name]
        ax.set_title(title, fontsize=9)
        label = f"{n} keypoints"
        if name in counts:
            c = counts[name]
            label += f"   KR {fmt(c.kr, 2)}  DR {fmt(c.dr, 2)}  SmAP {fmt(c.smap, 2)}"
        ax.set_xlabel(label, fontsize=9)
    fig.suptitle(f"shadowpose demo ({backend} pose backend; metrics against the clear photo)", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return path

