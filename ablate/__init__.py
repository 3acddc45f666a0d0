"""ablate: an experiment framework for learning-based STL planning."""

__version__ = "0.1.0"
