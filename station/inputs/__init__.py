"""Checks at the boundary: every file and value a person gives is checked once, here.

One module per job, each raising `StationError` with one line that names the file, the
value and what would be right:

- files.py: bounded reads of small files (config, register map, calibration JSON) that
  never hang on a device or a FIFO; output paths checked before any work starts.
- poses.py: joint angles within the robot's limits plus a stated margin, the fewest
  poses an identification can use.
- (a calibration JSON's own checks are station.model.calibration_doc, beside the model)
- config.py: a cell configuration's values have the types, lengths and finiteness of
  their defaults.
- numbers.py: one finite number from a CSV cell, or one line naming its place.
- register_map.py: `--map` / `register_map` as a built-in name, a fixture name or a file.

Readers call these; they do not re-implement them.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
