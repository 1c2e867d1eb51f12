"""Privacy tools: the Wiener reconstruction attack and face detectability."""

import numpy as np
import pytest

from shadowpose.film import simulate
from shadowpose.metrics.quality import psnr
from shadowpose.privacy.attacks import film_otf, wiener_attack
from shadowpose.privacy.faces import FaceDetector, face_detection_rate, matched_faces


def test_film_otf_is_a_low_pass_normalised_at_dc():
    otf = film_otf(64, 96, layers=2)
    assert otf[0, 0] == pytest.approx(1.0)
    assert otf[32, 48] < otf[0, 1] < 1.0              # falls with frequency
    assert film_otf(64, 96, layers=3)[5, 5] < otf[5, 5]  # more layers, less contrast


@pytest.mark.parametrize("layers", [2, 3])
def test_wiener_attack_recovers_part_of_the_image(astronaut, layers):
    rng = np.random.default_rng(4)
    gains = []
    for seed in range(3):
        film = simulate(astronaut, layers, rng=rng)
        attacked = wiener_attack(film, layers)
        assert attacked.shape == film.shape and attacked.dtype == np.uint8
        gains.append(psnr(astronaut, attacked) - psnr(astronaut, film))
    assert np.mean(gains) > 1.0, gains


def test_face_detection_through_film(astronaut):
    det = FaceDetector()
    faces = det.detect(astronaut)
    assert len(faces) == 1
    x0, y0, x1, y1 = faces[0].box
    assert 150 < (x0 + x1) / 2 < 300 and 50 < (y0 + y1) / 2 < 200     # her face
    assert matched_faces(faces, faces) == 1 and matched_faces(faces, []) == 0
    n_clear, n_found = face_detection_rate(det, [(astronaut, np.full_like(astronaut, 128))])
    assert (n_clear, n_found) == (1, 0)
