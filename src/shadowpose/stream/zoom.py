"""Zoom: each frame's network pass cropped to where its camera's people were (issue 40).

A person 2–6 m from a robot's camera fills a small part of its frame, and the film networks
read people best at about 96–160 px of body extent in their input (docs/benchmarks/pose.md,
"The person's size in the network input"). On video the part of the frame that holds the
people is known from the frames before: with ``zoom`` Z, a frame goes through the network
cropped to the region around every keypoint found in the last :data:`MEMORY` frames of its
chain (widened by :data:`MARGIN` x its longer side, and to at least 1/Z of the frame each way),
so the people fill more of a smaller box — more pixels per person for less than the whole frame
costs (benchmarks/stream/zoom_pass.py, docs/STREAM.md "Zoom"). A person one pass missed stays
inside the next crops. One frame in ``whole_every``, any
frame whose earlier frame held nobody, any whose region would cover most of the frame, and any
whose crop would show the people smaller than the whole frame does (people far apart, the
crop's box the smaller) go through whole: they find people who enter, and let the region
shrink again.

Deterministic: the frame a pose worker takes s-th (the frames' order) is cropped to the people
of the latest frame of its camera taken ``lag`` or more frames before it (``lag``: the pose
workers, so that frame is done or being done by another worker), waiting for every frame taken
before that one: two workers give the same records in every run.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

import numpy as np

from ..pose.keypoints import Person
from ..pose.openpose import NET_MULTIPLE, network_input_size, parse_resolution

#: the region's margin around the keypoints, as a share of the keypoints' longer extent (limbs
#: a frame's network missed, and the motion between the frames: a person at 30 frames/s moves
#: a few pixels a frame)
MARGIN = 0.25
#: a region covering more of the frame than this is no zoom: the frame goes through whole
MAX_REGION_SHARE = 0.8
#: a region holds every keypoint of the last this many frames of its chain (whole or cropped):
#: a person one pass missed stays inside the next crops, and a person who left frees the region
#: after about 2 x MEMORY frames
MEMORY = 5
#: one frame in this many goes through whole (new people are found there): each chain of
#: frames (see :class:`ZoomRegions`) has a whole-frame pass every this many of its frames
WHOLE_EVERY = 10
#: the zooms that can be asked for (the region at least 1/zoom of the frame each way); 1 is off
ZOOM_RANGE = (1.0, 3.0)
#: seconds between looks at ``stopped`` while a frame waits for an earlier one
POLL_S = 0.05
#: the zoomed passes' box, by default: the network's box scaled by this (352x272 → 256x192). A
#: region at zoom 1.75 in that box shows its people at about 1.27x their size in the whole frame
#: at the full box — near the size the networks read best — and costs about half a whole pass
ZOOM_BOX_SCALE = 0.73


#: the smallest zoom above 1 that can crop: below it a region of at least 1/zoom of the frame
#: each way covers more than MAX_REGION_SHARE of it, so every frame would go whole (1.12)
LEAST_ZOOM = float(np.ceil(100 / np.sqrt(MAX_REGION_SHARE)) / 100)


def check_zoom(zoom: float) -> float:
    """``zoom`` as a float, or ValueError naming the range (1 means off)."""
    lo, hi = ZOOM_RANGE
    try:
        value = float(zoom)
    except (TypeError, ValueError):
        raise ValueError(f"zoom must be a number in {lo:g}..{hi:g}, got {zoom!r}") from None
    if not lo <= value <= hi:
        raise ValueError(f"zoom must be in {lo:g}..{hi:g} (1: off), got {zoom!r}")
    if lo < value < LEAST_ZOOM:
        raise ValueError(f"zoom must be 1 (off) or {LEAST_ZOOM:g}..{hi:g}: below {LEAST_ZOOM:g} no region is "
                         f"smaller than {MAX_REGION_SHARE:.0%} of the frame, got {zoom!r}")
    return value


def zoomed_box(net_resolution, zoom_resolution=None) -> tuple[int, int]:
    """The box (w, h) of the zoomed passes of a network whose box is ``net_resolution`` ("WxH"
    or (w, h)): ``zoom_resolution`` if given, else each side scaled by :data:`ZOOM_BOX_SCALE`
    and rounded to a multiple of 16 (a -1 side stays -1)."""
    if zoom_resolution is not None:
        return parse_resolution(zoom_resolution)
    return tuple(side if side == -1 else max(NET_MULTIPLE, round(side * ZOOM_BOX_SCALE / NET_MULTIPLE) * NET_MULTIPLE)
                 for side in parse_resolution(net_resolution))


def keypoint_extent(people: Sequence[Person]) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1): the box around every keypoint of ``people``; None when nobody has one."""
    points = [p.keypoints[p.keypoints[:, 2] > 0, :2] for p in people]
    points = [q for q in points if len(q)]
    if not points:
        return None
    xy = np.concatenate(points)
    (x0, y0), (x1, y1) = xy.min(0), xy.max(0)
    return float(x0), float(y0), float(x1), float(y1)


def union_of(boxes) -> tuple[float, float, float, float] | None:
    """The box around boxes (x0, y0, x1, y1), Nones skipped; None if none is left."""
    boxes = [b for b in boxes if b is not None]
    if not boxes:
        return None
    x0, y0, x1, y1 = zip(*boxes)
    return min(x0), min(y0), max(x1), max(y1)


def region_of(extent, w: int, h: int, zoom: float, margin: float = MARGIN) -> tuple[int, int, int, int] | None:
    """The region (x0, y0, x1, y1) of a ``w`` x ``h`` image to crop to for people within
    ``extent`` (a box, image pixels): widened by ``margin`` x its longer side and to at least
    1/``zoom`` of the image each way, moved inside the image. None for no extent, or when the
    region would cover more than :data:`MAX_REGION_SHARE` of the image."""
    if extent is None:
        return None
    x0, y0, x1, y1 = extent
    pad = margin * max(x1 - x0, y1 - y0, 1.0)
    cw, ch = min(w, max(x1 - x0 + 2 * pad, w / zoom)), min(h, max(y1 - y0 + 2 * pad, h / zoom))
    cx = float(np.clip((x0 + x1) / 2, cw / 2, w - cw / 2))
    cy = float(np.clip((y0 + y1) / 2, ch / 2, h - ch / 2))
    box = (max(0, int(cx - cw / 2)), max(0, int(cy - ch / 2)),
           min(w, int(np.ceil(cx + cw / 2))), min(h, int(np.ceil(cy + ch / 2))))
    if (box[2] - box[0]) * (box[3] - box[1]) > MAX_REGION_SHARE * w * h:
        return None
    return box


def people_region(people: Sequence[Person], w: int, h: int, zoom: float,
                  margin: float = MARGIN) -> tuple[int, int, int, int] | None:
    """:func:`region_of` the keypoints of ``people``."""
    return region_of(keypoint_extent(people), w, h, zoom, margin)


def input_scale(estimator, w: int, h: int) -> float:
    """How much larger (>1) or smaller a ``w`` x ``h`` image is in ``estimator``'s network input
    (its box, turned as it turns it); 1 for an estimator without a box."""
    inner = getattr(estimator, "estimator", estimator)   # (one shared a call at a time)
    if not hasattr(inner, "net_resolution"):
        return 1.0
    nw, nh = network_input_size((w, h), inner.net_resolution, box=getattr(inner, "box", "fixed"))
    return min(nw / w, nh / h)


def predict_region(estimator, rgb: np.ndarray, region: tuple[int, int, int, int]) -> list[Person]:
    """The people ``estimator`` finds in ``region`` (x0, y0, x1, y1) of the HxWx3 uint8 image
    ``rgb``, in the image's pixels."""
    x0, y0, x1, y1 = region
    people = estimator.predict(np.ascontiguousarray(rgb[y0:y1, x0:x1]))
    for p in people:
        found = p.keypoints[:, 2] > 0
        p.keypoints[found, 0] += x0
        p.keypoints[found, 1] += y0
    return people


class ZoomRegions:
    """Where each camera's people were, shared by the pose workers of one stream.

    Args:
        zoom: the largest zoom (:data:`ZOOM_RANGE`; the region at least 1/zoom of the frame).
        lag: a frame is cropped by the people of a frame taken at least this many frames before
            it (the pose workers).
        stopped: tells a waiting worker that the stream stops (the frame then goes through whole).
        whole_every: one frame in this many goes through whole; a frame's region comes from the
            frame ``lag`` before it, so the frames form ``lag`` chains, each with a whole-frame
            pass every ``whole_every`` of its frames (a person who enters is found within
            ``lag`` x ``whole_every`` frames).
    """

    def __init__(self, zoom: float, lag: int, stopped: Callable[[], bool] = lambda: False,
                 whole_every: int = WHOLE_EVERY) -> None:
        self.zoom, self.lag, self.stopped = check_zoom(zoom), max(1, int(lag)), stopped
        if int(whole_every) < 1:
            raise ValueError(f"whole_every must be at least 1, got {whole_every!r}")
        self.whole_every = int(whole_every)
        self._changed = threading.Condition()
        self._recorded: set[int] = set()
        self._complete = -1                          # every frame taken up to this one is recorded
        self._last: dict[object, list[tuple]] = {}   # camera → [(seq, extents, passes since whole)], by seq
        self.zoomed = 0                              # frames that went through cropped

    def predict(self, whole, zoomed, seq: int, camera, rgb: np.ndarray) -> list[Person]:
        """The people of the frame taken ``seq``-th (of ``camera``): its region through the
        estimator ``zoomed``, or the whole frame through ``whole`` (see the module docstring);
        recorded for the frames after it. ``zoomed`` None: always whole (a camera whose network
        is never zoomed) — every frame taken must come through here, or later ones wait for it."""
        h, w = rgb.shape[:2]
        reference = self._reference(seq, camera)
        region = None
        history = reference[1] if reference is not None else ()
        if zoomed is not None and reference is not None and reference[2] + 1 < self.whole_every:
            region = region_of(union_of(history), w, h, self.zoom)
        if region is not None and input_scale(zoomed, region[2] - region[0], region[3] - region[1]) < \
                input_scale(whole, w, h):
            region = None   # people far apart: the crop in its smaller box would show them smaller than the frame does
        people = whole.predict(rgb) if region is None else predict_region(zoomed, rgb, region)
        # the region keeps everyone seen in the chain's last MEMORY frames: a person one pass missed
        # stays in the next crops (and is found again) instead of falling out of them
        history = ((keypoint_extent(people),) + history)[:MEMORY]
        self._record(seq, camera, history, 0 if region is None else reference[2] + 1)
        return people

    def _reference(self, seq: int, camera):
        """The latest record of ``camera`` among the frames taken ``lag`` or more before ``seq``,
        once every one of those is recorded; None if there is none (or the stream stops)."""
        upto = seq - self.lag
        with self._changed:
            while self._complete < upto:
                if self.stopped():
                    return None
                self._changed.wait(POLL_S)
            earlier = [r for r in self._last.get(camera, ()) if r[0] <= upto]
            return earlier[-1] if earlier else None

    def _record(self, seq: int, camera, history: tuple, since_whole: int) -> None:
        with self._changed:
            if since_whole:
                self.zoomed += 1
            records = self._last.setdefault(camera, [])
            records.append((seq, history, since_whole))
            records.sort(key=lambda r: r[0])
            del records[:-2 * self.lag - 2]   # enough for the frames still to come
            self._recorded.add(seq)
            while self._complete + 1 in self._recorded:
                self._complete += 1
                self._recorded.discard(self._complete)
            self._changed.notify_all()


__all__ = ["LEAST_ZOOM", "MARGIN", "MEMORY", "WHOLE_EVERY", "ZOOM_BOX_SCALE", "ZOOM_RANGE", "ZoomRegions", "check_zoom", "keypoint_extent",
           "input_scale", "people_region", "predict_region", "region_of", "union_of", "zoomed_box"]
