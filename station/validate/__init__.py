"""Validation of a calibration on fresh poses: which poses, and what the figures say.

  evaluation  the validation plan (fresh poses, compensated and not), its evaluation
              and report
The validation's run (collect the poses, evaluate, write V.json) is `station.run.validate`.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
