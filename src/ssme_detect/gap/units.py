"""Moved to :mod:`ssme_detect.core.units` in 0.3; this path goes in 0.4."""

from ssme_detect._moved import alias

alias(__name__)
