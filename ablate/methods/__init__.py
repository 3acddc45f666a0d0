"""Planning methods under one interface, so every figure compares like with like.

A method maps (formula, initial state) to K candidate plans: controls (K, T, m) and the
states it predicts (K, T+1, n). :func:`ablate.evaluate.evaluate` rolls every method's controls
through the env's dynamics and scores them with exact robustness, whatever the method.

- ``grad`` / ``grad_lite``: the demonstration solver at test time (64 inits, 50 / 10 iterations);
- ``cem``: the cross-entropy method over control sequences;
- ``learned``: a trained run (any encoder x backbone, including the guided ``ctg`` and
  ``ltldog`` backbones), optionally followed by gradient refinement of its best samples.
"""

from ablate.methods import cem, grad, learned  # noqa: F401  (fill the registry)
from ablate.methods.base import METHODS, Method, Plans, make, register

__all__ = ["METHODS", "Method", "Plans", "make", "register"]
