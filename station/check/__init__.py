"""The quick drift check's judgement: reference poses against a calibration.

  compare  thresholds, the verdict (ok / watch / recalibrate), reference poses
  plot     the drift trend of a robot as a PNG
The check's run (collect, compare, record) is `station.run.check`.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
