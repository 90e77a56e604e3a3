"""The flagship study: the Space Shuttle Main Engine, after Duyar & Merrill (1992).

Everything here composes the generic stages (:mod:`ssme_detect.ident`,
:mod:`ssme_detect.residuals`, :mod:`ssme_detect.detect`, :mod:`ssme_detect.classify`) with the
nonlinear engine (:mod:`ssme_detect.engine`); nothing below imports it.

- :mod:`~ssme_detect.ssme.identification`: the 25 point models, the linked model and their
  validation.
- :mod:`~ssme_detect.ssme.engine_residuals`: the cached linked model, and engine runs to the
  residuals of eqs. (11)-(12).
- :mod:`~ssme_detect.ssme.scenarios`: fault-case libraries over random profiles.
- :mod:`~ssme_detect.ssme.reproduce`: the paper's pipeline and its two tests.
- :mod:`~ssme_detect.ssme.deficits`, :mod:`~ssme_detect.ssme.features`,
  :mod:`~ssme_detect.ssme.evidence`, :mod:`~ssme_detect.ssme.diagnoser`,
  :mod:`~ssme_detect.ssme.diagnoser_store`, :mod:`~ssme_detect.ssme.diagnoser_training`,
  :mod:`~ssme_detect.ssme.diagnoser_report`: the diagnosis level beyond the paper (every fault
  mode, "unknown", severity with an interval) and its measurement.
"""
