"""Files in and out: images (:mod:`.images`), atomic writes and JSON (:mod:`.files`), the
per-item result cache of long runs (:mod:`.cache`), and the tables and figures every
report shares (:mod:`.reports`).

Every reader turns a bad input into an :class:`~shadowpose.errors.InputError` whose
message names the file and the problem in one line; every writer writes to a temporary
name in the destination folder and renames it, so a crash never leaves a half-written file.
"""

from .files import atomic_path, check_output_dir, check_output_file, read_json, stderr_silenced, write_json
from .images import IMAGE_SUFFIXES, is_image_path, iter_image_paths, load_image, to_rgb_uint8, write_image

__all__ = ["IMAGE_SUFFIXES", "atomic_path", "check_output_dir", "check_output_file", "is_image_path", "iter_image_paths", "load_image", "read_json",
           "stderr_silenced", "to_rgb_uint8", "write_image", "write_json"]
