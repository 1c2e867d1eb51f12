"""The README's Python examples run as written."""

import re

from conftest import REPO


def test_readme_python_examples_run(openpose_model_path, capsys):
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "Nose" in out and "confidence" in out


def test_readme_names_the_two_setup_commands():
    text = (REPO / "README.md").read_text()
    assert "make demo" in text and "make test" in text
    makefile = (REPO / "Makefile").read_text()
    assert re.search(r"^demo:", makefile, re.M) and re.search(r"^test:", makefile, re.M)


def test_the_film_network_example_in_pose_md_runs(openpose_model_path, capsys):
    text = (REPO / "docs" / "POSE.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "openpose-film" in b]
    assert blocks
    for code in blocks:
        exec(compile(code, "docs/POSE.md", "exec"), {})
    assert "keypoints through 3 layers of film" in capsys.readouterr().out


def test_the_python_examples_in_film_md_run(capsys):
    text = (REPO / "docs" / "FILM.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "docs/FILM.md", "exec"), {})
    assert re.search(r"\(\d+, \d+, 3\) \d+", capsys.readouterr().out)   # the second model's image and JPEG quality
