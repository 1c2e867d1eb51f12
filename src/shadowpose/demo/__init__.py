"""``shadowpose demo``: what shadowpose does, with nothing to download but the pose model.

On scikit-image's ``astronaut`` photo (public domain, NASA; shipped inside scikit-image)
seen through simulated film (:mod:`.photo`), and on a generated covered clip through
`run`'s pipeline (:mod:`.clip`). The demo writes, into the output folder:

- ``demo.png``: the clear photo (what the camera never sees) / the film image at 2 layers /
  shadowpose's skeletons on the film image and on a blank canvas (what is kept) / the
  paper's pipeline (enhancer + original network) — KR and PCK@0.1 against the clear photo;
- ``layers.png``: both methods at 1, 2 and 3 layers side by side;
- ``clip_skeletons.gif``: the clip's tracked skeletons on a blank canvas, one colour per id;
- ``clip.jsonl``: the clip's records, as `shadowpose run --jsonl` writes them;
- ``covered_clip.mp4``: the clip as the covered camera saw it (a source for `run` and its viewer);
- ``<clear|shadowpose|paper>_keypoints.json``: the photo's keypoints at 2 layers (OpenPose JSON);
- ``summary.json``: every number above, and what each figure panel shows.

Without an installed default enhancer model the dark-channel-prior enhancer stands in for
the paper's (and the demo says so).
"""

from __future__ import annotations

from pathlib import Path

from ..assets import demo_image  # noqa: F401  (the demo photo; `from shadowpose.demo import demo_image` is documented)
from ..io import write_json
from ..io.reports import fmt
from ..pose.formats import write_openpose_json
from .clip import run_clip
from .photo import MAIN_LAYERS, METHODS, compare, layers_figure, main_figure

#: the main figure's panels, left to right (summary.json says so to its readers and tests)
MAIN_PANELS = ("clear", "film", "shadowpose", "shadowpose_kept", "paper")
PAPER_BACKEND = "openpose"


def _enhancer():
    from ..enhance import create_enhancer, shipped_weights

    if shipped_weights("default") is not None:
        return create_enhancer("default"), "default"
    return create_enhancer("dcp"), "dcp (no default model installed)"


def run_demo(out: Path, backend: str | None = None, **estimator_options) -> dict[str, Path]:
    """Write the demo's figures, clip and keypoints into ``out`` (see the module docstring).

    ``backend`` is shadowpose's film network (default: `run`'s,
    :data:`~shadowpose.stream.pipeline.RUN_BACKEND`); ``estimator_options`` (e.g.
    ``net_resolution``) go to :func:`shadowpose.pose.create_estimator` for it.
    """
    from ..pose import create_estimator
    from ..stream.pipeline import RUN_BACKEND, RUN_NET_RESOLUTION

    backend = backend or RUN_BACKEND
    options = {"net_resolution": RUN_NET_RESOLUTION, **{k: v for k, v in estimator_options.items() if v is not None}}
    clear = demo_image()
    film_net = create_estimator(backend, **options)
    original = create_estimator(PAPER_BACKEND)
    enhancer, enhancer_label = _enhancer()
    comparison = compare(clear, film_net, original, enhancer)

    out.mkdir(parents=True, exist_ok=True)
    at_main = comparison.readings[MAIN_LAYERS]
    written = {"figure": main_figure(out / "demo.png", comparison, backends=(
        film_net.name, f"{enhancer_label} enhancer + {original.name}")),
        "layers_figure": layers_figure(out / "layers.png", comparison)}
    written["clear_keypoints"] = write_openpose_json(out / "clear_keypoints.json", comparison.reference)
    for m in METHODS:
        written[f"{m}_keypoints"] = write_openpose_json(out / f"{m}_keypoints.json", at_main[m].people)
    box = options["net_resolution"]
    clip = run_clip(clear, out, MAIN_LAYERS, backend=backend,
                    net_resolution=box if isinstance(box, str) else "x".join(map(str, box)))
    written.update(records=clip.records, animation=clip.animation, covered=clip.covered)
    written["summary"] = write_json(out / "summary.json", {
        "photo": {"name": "astronaut (scikit-image)", "size": list(clear.shape[1::-1]),
                  "reference_keypoints": sum(p.num_parts for p in comparison.reference),
                  "methods": {"shadowpose": film_net.name, "paper": f"{enhancer_label} + {original.name}",
                              "reference": f"{original.name} on the clear photo"},
                  "main_layers": MAIN_LAYERS, "main_panels": list(MAIN_PANELS), "scores": comparison.scores()},
        "clip": {"frames": clip.frames, "layers": MAIN_LAYERS, "ids": clip.ids, "summary": clip.summary_line},
        "files": {k: Path(v).name for k, v in written.items() if v is not None}}, indent=1)

    ours, paper = (at_main[m] for m in METHODS)
    print(f"shadowpose run: {clip.summary_line}")
    print(f"shown: through {MAIN_LAYERS} layers of film shadowpose's film network ({film_net.name}) finds "
          f"KR {fmt(ours.kr, 2)} / PCK {fmt(ours.pck, 2)} of the clear photo's keypoints, the paper's pipeline "
          f"KR {fmt(paper.kr, 2)} / PCK {fmt(paper.pck, 2)} (1-3 layers: layers.png); a {clip.frames}-frame "
          f"covered clip through `run`: ids {', '.join(map(str, clip.ids)) or 'none'}, keypoints only")
    print(f"files: {out}/demo.png, layers.png, clip_skeletons.gif, clip.jsonl, summary.json; live viewer: "
          f"shadowpose run --source {out}/covered_clip.mp4 --loop --serve 8080, then open http://127.0.0.1:8080/")
    return written
