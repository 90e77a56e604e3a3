"""The chain on live streams: residuals, detectors and diagnosis one sample at a time.

- :mod:`~ssme_detect.monitor.chain`: :class:`Chain`, what a monitor runs (a residual
  generator, a detector, an optional window diagnoser, the channel names), and its batch
  pipeline :meth:`Chain.batch`.
- :mod:`~ssme_detect.monitor.windows`: the diagnoser protocol and :class:`GLRWindows`,
  the onset and window an alarm selects.
- :mod:`~ssme_detect.monitor.policy`: what happens to late, missing, duplicated,
  out-of-order and malformed samples.
- :mod:`~ssme_detect.monitor.events`: the events a monitor emits (JSON lines).
- :mod:`~ssme_detect.monitor.monitor`: :class:`Monitor`, many streams stepped together;
  :mod:`~ssme_detect.monitor.rows` keeps their state in the rows of shared arrays, and
  :mod:`~ssme_detect.monitor.episodes` their alarm episodes.
- :mod:`~ssme_detect.monitor.checkpoint`: saving and resuming a monitor's state.
- :mod:`~ssme_detect.monitor.parse` and :mod:`~ssme_detect.monitor.sources`: samples
  from CSV or JSON lines, standard input, a growing file, a socket, a recorded run.
- :mod:`~ssme_detect.monitor.plant`: the chain of a plant model and a calibrated
  detector (``ssme-detect identify --data`` / ``calibrate``).
"""

from ssme_detect.monitor.chain import Chain, ChainResult, Episode
from ssme_detect.monitor.checkpoint import load_checkpoint, save_checkpoint
from ssme_detect.monitor.events import Event
from ssme_detect.monitor.monitor import Monitor
from ssme_detect.monitor.parse import Columns, Sample
from ssme_detect.monitor.plant import plant_chain
from ssme_detect.monitor.policy import SamplePolicy
from ssme_detect.monitor.windows import GLRWindows, Window, WindowDiagnoser

__all__ = [
    "Chain",
    "ChainResult",
    "Columns",
    "Episode",
    "Event",
    "GLRWindows",
    "Monitor",
    "Sample",
    "SamplePolicy",
    "Window",
    "WindowDiagnoser",
    "load_checkpoint",
    "plant_chain",
    "save_checkpoint",
]
