"""shadowpose: privacy-preserving pose estimation through a film-covered camera."""

__version__ = "0.1.0"
