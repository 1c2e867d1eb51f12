"""`shadowpose privacy-audit`: face detectability and fidelity of film, enhanced and attacked images."""

import json

import numpy as np
import pytest

from shadowpose.privacy.audit import AuditConfig, privacy_audit
from shadowpose.cli import main
from shadowpose.errors import InputError
from shadowpose.film.dataset import simulate_folder
from shadowpose.io import write_image


@pytest.fixture(scope="module")
def pairs(tmp_path_factory, astronaut):
    src = tmp_path_factory.mktemp("photos")
    write_image(src / "astronaut.png", astronaut)
    write_image(src / "wall.png", np.full((240, 320, 3), 150, np.uint8))   # no face
    out = tmp_path_factory.mktemp("pairs")
    simulate_folder([src / "astronaut.png", src / "wall.png"], out, layers=(1, 2), seed=0, progress=False)
    return out


def test_audit_counts_faces_and_fidelity_per_kind(pairs, tmp_path):
    cfg = AuditConfig(enhancer="none", attacks=["wiener", "clahe"])
    audit = privacy_audit(pairs, tmp_path / "audit", cfg, progress=False)
    assert list(audit["by_layers"]) == ["1", "2"] and audit["kinds"] == ["shadow", "enhanced", "wiener", "clahe"]
    for n, g in audit["by_layers"].items():
        assert g["pairs"] == 2 and g["faces_clear"] == 1 and g["images_with_faces"] == 1
        k = g["kinds"]
        # enhancer "none" leaves the film image as it is: the same faces, the same PSNR
        assert k["enhanced"] == k["shadow"]
        assert all(v["face_rate"] in (0.0, 1.0) for v in k.values())
        assert g["privacy_kept"] is None   # one clear face: too few to state it from
        # the white-box attack gets closer to the clear image than the film image is
        assert k["wiener"]["psnr"] > k["shadow"]["psnr"] + 0.5, (n, k)
        best = g["best_attack_by_psnr"]
        assert best in ("wiener", "clahe") and k[best]["psnr"] >= max(k["wiener"]["psnr"], k["clahe"]["psnr"])
        # the margin is the best attack against the pipeline's output (here the film image itself)
        m = g["privacy_margin"]
        assert m["psnr_db"] == pytest.approx(k[best]["psnr"] - k["enhanced"]["psnr"]) and m["psnr_db"] > 0.5
        assert m["face_rate"] == pytest.approx(k[best]["face_rate"] - k["enhanced"]["face_rate"])
    out = tmp_path / "audit"
    assert {p.name for p in out.iterdir()} == {"audit.json", "audit.md", "per_image.csv", "face_detection.png", "cache"}
    assert json.loads((out / "audit.json").read_text())["by_layers"] == audit["by_layers"]
    md = (out / "audit.md").read_text()
    assert "| 2 | 1 | 1 |" in md and "face rate wiener" in md and "PSNR clahe (dB)" in md
    assert "Privacy margin" in md and f"| 2 | `{audit['by_layers']['2']['best_attack_by_psnr']}` | +" in md
    assert len((out / "per_image.csv").read_text().splitlines()) == 1 + 4


def test_audit_resumes_from_its_cache_and_refuses_other_settings(pairs, tmp_path, monkeypatch):
    out = tmp_path / "audit"
    first = privacy_audit(pairs, out, AuditConfig(enhancer="none", attacks=["wiener"]), progress=False)

    def no_detection(self, rgb):
        raise AssertionError("detected again instead of reading the cache")

    monkeypatch.setattr("shadowpose.privacy.faces.FaceDetector.detect", no_detection)
    again = privacy_audit(pairs, out, AuditConfig(enhancer="none", attacks=["wiener"]), progress=False)
    assert again["by_layers"] == first["by_layers"]
    with pytest.raises(InputError, match="other settings"):
        privacy_audit(pairs, out, AuditConfig(enhancer="none", attacks=["clahe"]), progress=False)


def test_audit_rejects_clashing_attack_names(pairs, tmp_path):
    with pytest.raises(InputError, match="named twice"):
        privacy_audit(pairs, tmp_path / "a", AuditConfig(enhancer="none", attacks=["wiener", "wiener"]), progress=False)


def test_cli_privacy_audit_missing_folder(tmp_path, capsys):
    assert main(["privacy-audit", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope: no such folder" in err[0]
    assert not (tmp_path / "o").exists()


def test_the_shipped_attacker_is_a_default_attack_and_undoes_film(astronaut):
    """`attacker` (trained for fidelity, not pose) gets much closer to the clear image than the
    film image is, at every layer count — the reason an audit runs it by default."""
    from shadowpose.privacy.audit import default_attacks
    from shadowpose.enhance import create_enhancer
    from shadowpose.film import simulate
    from shadowpose.metrics.quality import psnr, ssim

    assert default_attacks() == ["wiener", "attacker"]
    attacker = create_enhancer("attacker")
    for layers in (1, 2, 3):
        film = simulate(astronaut, layers=layers, rng=11)
        rec = attacker.enhance(film)
        assert psnr(astronaut, rec) > psnr(astronaut, film) + 1.0, layers
        assert ssim(astronaut, rec) > ssim(astronaut, film), layers


def test_audit_says_when_the_clear_images_hold_no_face(tmp_path):
    from shadowpose.privacy.audit import NO_FACES_NOTE

    src = tmp_path / "photos"
    src.mkdir()
    write_image(src / "wall.png", np.full((240, 320, 3), 150, np.uint8))
    simulate_folder([src / "wall.png"], tmp_path / "pairs", layers=(1,), seed=0, progress=False)
    audit = privacy_audit(tmp_path / "pairs", tmp_path / "audit", AuditConfig(enhancer="none", attacks=["wiener"]),
                          progress=False)
    g = audit["by_layers"]["1"]
    assert g["faces_clear"] == 0 and g["privacy_kept"] is None and g["kinds"]["wiener"]["psnr"] is not None
    assert NO_FACES_NOTE in (tmp_path / "audit" / "audit.md").read_text()


def test_privacy_kept_is_stated_only_from_enough_clear_faces():
    """19 clear faces: the rates are there, the privacy kept is not (one face moves a rate by
    more than 0.05), and the report says why; 20: it is stated."""
    from shadowpose.privacy.audit import MIN_CLEAR_FACES, few_faces_note, summarize

    def rows(faces):   # one pair per face, found again in the film image for every third
        return [{"faces_clear": 1, "faces_found_shadow": int(i % 3 == 0), "psnr_shadow": 20.0, "ssim_shadow": 0.5}
                for i in range(faces)]

    few = summarize(rows(MIN_CLEAR_FACES - 1), ["shadow"])
    assert few["privacy_kept"] is None and few["kinds"]["shadow"]["face_rate"] == pytest.approx(7 / 19)
    note = few_faces_note({"1": few})
    assert note and "19 faces" in note and f"fewer than {MIN_CLEAR_FACES}" in note
    enough = summarize(rows(MIN_CLEAR_FACES), ["shadow"])
    assert enough["privacy_kept"] == pytest.approx(1 - 7 / 20) and few_faces_note({"1": enough}) is None
    assert few_faces_note({"1": summarize([], ["shadow"])}) is None   # no face at all: the other note
