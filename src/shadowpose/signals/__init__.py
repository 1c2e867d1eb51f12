"""What a robot asks of the keypoints: where each person is, which way they face, whether
they engage, gesture, sit, lie or fall — from the body, never the face (docs/SIGNALS.md).

Pure numpy over tracked COCO-18 keypoints; :class:`SignalTracker` is the entry point.
"""

from .camera import Camera, load_camera_info
from .tracker import PersonSignals, SignalTracker, track_signals

__all__ = ["Camera", "PersonSignals", "SignalTracker", "load_camera_info", "track_signals"]
