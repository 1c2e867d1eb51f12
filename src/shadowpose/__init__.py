"""shadowpose: privacy-preserving pose estimation through a film-covered camera.

>>> from shadowpose import create_estimator, load_image
>>> people = create_estimator("openpose").predict(load_image("photo.jpg"))  # doctest: +SKIP
"""

from .errors import InputError, ModelError, ShadowposeError
from .io import load_image
from .pose import BACKENDS, Person, PoseEstimator, create_estimator
from .signals import SignalTracker


def __getattr__(name: str):
    # the pipeline pulls in torch and the enhancers: import it only when asked for
    if name == "Pipeline":
        from .stream.pipeline import Pipeline

        return Pipeline
    raise AttributeError(f"module 'shadowpose' has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "BACKENDS", "InputError", "ModelError", "Person", "Pipeline", "PoseEstimator", "ShadowposeError", "SignalTracker",
    "__version__", "create_estimator", "load_image",
]
