"""The robot and cable model, and a calibration as data: no devices, and no files but its
own (CAL.json, a pose CSV, the digests of files).

  kinematics   forward kinematics of the DH chain and its Jacobian (`Geometry`)
  parameters   the calibration parameter vector: names, units, layout
  measurement  the cable-length models (joints, cartesian) and their Jacobian
  data         pose data (`PoseData`) and the RobotCali CSV layout
  calibration  a calibration and its JSON file (`Calibration`, CAL.json)
  correction   non-parametric length corrections (RBF) and their JSON
  envelope     the joint-space region a calibration is valid in
  plausibility the parameters rule: no deviation beyond PRIOR_SIGMAS prior sigmas
  digest       content digests (SHA-256) of calibrations and files; same-robot checks
  report       plain-text summaries of calibrations for the terminal
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
