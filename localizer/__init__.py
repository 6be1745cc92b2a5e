"""Biomimetic sign-aided localization for underground mine roadways.

The localizer runs on recorded data from any source: it never imports ``minesim``.
The shared vocabulary (types, protocol, errors, map) sits at the top; the fusion core
(:mod:`localizer.core`) and the baselines are pure numpy/scipy; perception, file I/O
(:mod:`localizer.io`), evaluation, plots, viewers (:mod:`localizer.viz`) and the
orchestration of runs (:mod:`localizer.pipeline`) are edges around them; test support is
in :mod:`localizer.testing`, the recognizer's training in :mod:`localizer.training`.
"""

__version__ = "0.1.0"
