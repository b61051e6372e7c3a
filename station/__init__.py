"""Robot calibration station: collect drawstring cable lengths at planned robot poses,
identify the robot's kinematic errors, and certify the result.

Layering: `station` uses `drivers` (wire protocols) through small protocols; `drivers`
never imports `station`. See docs/ and ../shared/DESIGN.md.

One BLAS thread unless the user says otherwise (OPENBLAS_NUM_THREADS, OMP_NUM_THREADS):
the station's matrices are small (a few hundred rows), where a BLAS thread pool costs more
than it saves, and the station's own processes (the TUI, the virtual cell's devices, the
test workers) already share the cores; set before numpy is first imported.
"""

import os as _os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")

__version__ = "0.1.0"
