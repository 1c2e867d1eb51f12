"""Keypoint file formats: OpenPose's per-image JSON, COCO results, COCO ground truth.

- OpenPose JSON (``<image stem>_keypoints.json``): ``{"version": 1.3, "people":
  [{"pose_keypoints_2d": [x, y, c, ...]}]}`` with 18 × 3 numbers per person (COCO-18
  order, c = 0 for a missing part), as OpenPose writes with ``--model_pose COCO``, so
  existing OpenPose tooling reads it. The reader also accepts OpenPose's BODY_25 files.
- COCO results: a list of ``{"image_id", "category_id": 1, "keypoints": [x, y, v] × 17,
  "score"}``, the input of pycocotools' COCOeval.
- COCO ground truth (``person_keypoints_*.json``): read into COCO-18 people by image.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io import read_json, write_json
from .keypoints import NUM_COCO18, Person, coco17_to_coco18, coco18_to_coco17

OPENPOSE_JSON_VERSION = 1.3
#: BODY_25 → COCO-18: BODY_25 is COCO-18 with MidHip inserted at 8 and six foot points after.
BODY25_TO_COCO18_INDEX = (0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18)


def openpose_json_name(image_path: str | os.PathLike) -> str:
    """OpenPose's file name for an image's keypoints: ``<stem>_keypoints.json``."""
    return f"{Path(image_path).stem}_keypoints.json"


def to_openpose_dict(people: Iterable[Person], ids: Iterable[int] | None = None) -> dict[str, Any]:
    """People → an OpenPose JSON document (COCO-18 layout). ``ids``: OpenPose's
    ``person_id`` of each person (tracking ids; default, and for an id of 0: -1, untracked)."""
    people = list(people)
    ids = list(ids) if ids is not None else [0] * len(people)
    return {
        "version": OPENPOSE_JSON_VERSION,
        "people": [
            {"person_id": [i if i else -1], "pose_keypoints_2d": [round(float(v), 3) for v in p.keypoints.reshape(-1)]}
            for p, i in zip(people, ids)
        ],
    }


def write_openpose_json(path: str | os.PathLike, people: Iterable[Person], ids: Iterable[int] | None = None) -> Path:
    """Write one image's people as an OpenPose JSON file (atomically)."""
    return write_json(path, to_openpose_dict(people, ids))


def from_openpose_dict(doc: Mapping[str, Any], source: str = "<dict>") -> list[Person]:
    """An OpenPose JSON document (COCO-18 or BODY_25 layout) → people."""
    if not isinstance(doc, Mapping) or not isinstance(doc.get("people"), list):
        raise InputError(f"{source}: not an OpenPose keypoints file (no 'people' list)")
    people = []
    for n, entry in enumerate(doc["people"]):
        flat = np.asarray(entry.get("pose_keypoints_2d", []) if isinstance(entry, Mapping) else [], np.float32)
        if flat.size == NUM_COCO18 * 3:
            kp = flat.reshape(NUM_COCO18, 3)
        elif flat.size == 25 * 3:
            kp = flat.reshape(25, 3)[list(BODY25_TO_COCO18_INDEX)]
        else:
            raise InputError(
                f"{source}: person {n} has {flat.size} pose_keypoints_2d numbers "
                f"(expected 54 for COCO-18 or 75 for BODY_25)"
            )
        kp = kp.copy()
        kp[kp[:, 2] <= 0] = 0.0
        present = kp[:, 2] > 0
        score = float(kp[present, 2].mean()) if present.any() else 0.0
        people.append(Person(kp, score))
    return people


def read_openpose_json(path: str | os.PathLike) -> list[Person]:
    """Read an OpenPose JSON keypoints file."""
    return from_openpose_dict(read_json(path), str(path))


def to_coco_results(items: Iterable[tuple[int, Iterable[Person]]]) -> list[dict[str, Any]]:
    """(image_id, people) pairs → COCO keypoint results (17 keypoints, v = 1 if present)."""
    out = []
    for image_id, people in items:
        for p in people:
            kp17 = coco18_to_coco17(p.keypoints)
            flat = []
            for x, y, c in kp17:
                flat += [round(float(x), 2), round(float(y), 2), 1 if c > 0 else 0]
            out.append({"image_id": int(image_id), "category_id": 1, "keypoints": flat,
                        "score": round(float(p.score), 5)})
    return out


def write_coco_results(path: str | os.PathLike, items: Iterable[tuple[int, Iterable[Person]]]) -> Path:
    """Write COCO keypoint results to one JSON file (atomically)."""
    return write_json(path, to_coco_results(items))


def read_coco_results(path: str | os.PathLike) -> dict[int, list[Person]]:
    """Read COCO keypoint results into people by image id.

    The results' visibility flags become confidences 0/1 (COCO results carry none).
    """
    doc = read_json(path)
    if not isinstance(doc, list):
        raise InputError(f"{path}: not a COCO results file (expected a JSON list)")
    by_image: dict[int, list[Person]] = {}
    for n, r in enumerate(doc):
        try:
            kp17 = np.asarray(r["keypoints"], np.float32).reshape(17, 3)
            image_id = int(r["image_id"])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{path}: entry {n} is not a COCO keypoint result") from None
        kp17[:, 2] = (kp17[:, 2] > 0).astype(np.float32)
        by_image.setdefault(image_id, []).append(Person(coco17_to_coco18(kp17), float(r.get("score", 0.0))))
    return by_image


#: The person category of a COCO file that has none (pycocotools needs one to score results).
PERSON_CATEGORY = {"id": 1, "name": "person", "supercategory": "person"}


def _coco_models():
    """The pydantic schema of a COCO ground-truth file: exact types (a keypoint given as the
    string "12.0" is refused, not converted), finite numbers, 17 × 3 keypoints, a 4-number box."""
    from typing import Annotated

    from pydantic import BaseModel, ConfigDict, Field

    number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
    integer = Annotated[int, Field(strict=True)]

    class Image(BaseModel):
        model_config = ConfigDict(extra="allow")
        id: integer
        file_name: Annotated[str, Field(strict=True, min_length=1)]

    class Entry(BaseModel):   # every annotation: pycocotools indexes them all by image and id
        model_config = ConfigDict(extra="allow")
        image_id: integer
        id: integer | None = None
        category_id: integer = 1

    class Person(Entry):      # a person annotation: read by the metrics
        keypoints: Annotated[list[number], Field(min_length=3 * 17, max_length=3 * 17)]
        bbox: Annotated[list[Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]],
                        Field(min_length=4, max_length=4)]
        iscrowd: Annotated[int, Field(strict=True, ge=0, le=1)] = 0
        area: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)] | None = None
        num_keypoints: Annotated[int, Field(strict=True, ge=0, le=17)] | None = None

    class Category(BaseModel):
        model_config = ConfigDict(extra="allow")
        id: integer

    return Image, Entry, Person, Category


def _validate_coco(path: Path, doc: dict) -> None:
    """Check every image, annotation and category up front with one schema (pycocotools and
    numpy would fail deep inside, after the whole pose run), naming the file, the entry and
    the field of the first problem. Completes what pycocotools needs and COCO files may
    leave out: a person annotation's ``area`` (its box's) and ``num_keypoints``, an
    annotation's ``id``, ``category_id`` (1) and ``iscrowd`` (0), and the person category."""
    from pydantic import ValidationError

    Image, Entry, Person, Category = _coco_models()
    doc.setdefault("categories", [dict(PERSON_CATEGORY)])
    if not isinstance(doc["categories"], list):
        raise InputError(f"{path}: categories must be a list, got {type(doc['categories']).__name__}")
    for kind, entries in (("images", doc["images"]), ("annotations", doc["annotations"]),
                          ("categories", doc["categories"])):
        for i, entry in enumerate(entries):
            if not isinstance(entry, Mapping):
                raise InputError(f"{path}: {kind}[{i}] is {type(entry).__name__}, not an object")
            model = {"images": Image, "categories": Category}.get(kind)
            if model is None:
                # category 1 (the default) is a person and must have keypoints; other objects only need ids
                model = Person if entry.get("category_id", 1) == 1 else Entry
            try:
                model.model_validate(entry)
            except ValidationError as exc:
                err = exc.errors()[0]
                field = ".".join(map(str, err["loc"])) or "entry"
                raise InputError(f"{path}: {kind}[{i}] {field}: {err['msg']}") from None
    first: dict[int, int] = {}
    for i, im in enumerate(doc["images"]):   # one id, one image: results are keyed by it
        if first.setdefault(im["id"], i) != i:
            raise InputError(f"{path}: images[{i}] id: {im['id']} is also the id of images[{first[im['id']]}]")
    used = {a["id"] for a in doc["annotations"] if a.get("id") is not None}
    fresh = max(used, default=0) + 1
    for a in doc["annotations"]:
        a.setdefault("category_id", 1)
        a.setdefault("iscrowd", 0)
        if a.get("id") is None:
            a["id"], fresh = fresh, fresh + 1
        if a["category_id"] == 1 and a.get("area") is None:
            a["area"] = float(a["bbox"][2] * a["bbox"][3])
        if a.get("num_keypoints") is None:   # COCOeval ignores people with none
            a["num_keypoints"] = sum(1 for v in a["keypoints"][2::3] if v > 0) if a["category_id"] == 1 else 0


class CocoGroundTruth:
    """COCO person-keypoint ground truth, indexed by image id and file name.

    Attributes:
        path: the annotation file.
        data: the parsed JSON document.
        image_id_by_name: file name (basename) → image id.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        doc = read_json(self.path)
        if not isinstance(doc, Mapping) or not isinstance(doc.get("images"), list) \
                or not isinstance(doc.get("annotations"), list):
            raise InputError(f"{self.path}: not a COCO annotation file (needs 'images' and 'annotations')")
        _validate_coco(self.path, doc)
        self.data = doc
        self.image_id_by_name = {Path(im["file_name"]).name: int(im["id"]) for im in doc["images"]}
        self.images = {int(im["id"]): im for im in doc["images"]}
        self._anns: dict[int, list[dict]] = {}
        for a in doc["annotations"]:
            if a["category_id"] == 1:
                self._anns.setdefault(int(a["image_id"]), []).append(a)

    def image_id(self, image_path: str | os.PathLike) -> int:
        name = Path(image_path).name
        try:
            return self.image_id_by_name[name]
        except KeyError:
            raise InputError(f"{image_path}: no image named {name} in {self.path}") from None

    def annotations(self, image_id: int) -> list[dict]:
        """The person annotations of an image (COCO dicts, crowd regions included)."""
        return self._anns.get(int(image_id), [])

    def people(self, image_id: int, include_crowd: bool = False) -> list[Person]:
        """The labelled people of an image as COCO-18 :class:`Person` (confidence 1 = labelled)."""
        out = []
        for a in self.annotations(image_id):
            if a.get("iscrowd", 0) and not include_crowd:
                continue
            kp = coco17_to_coco18(np.asarray(a["keypoints"], np.float32).reshape(17, 3))
            out.append(Person(kp, 1.0, extra={"bbox": a.get("bbox"), "area": a.get("area"), "id": a.get("id")}))
        return out
