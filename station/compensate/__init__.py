"""Applying a calibration to robot targets (`station compensate`).

  frames.py           quaternions (RAPID order w, x, y, z), tool0 and the TCP (`--tool`)
  pose.py             full-pose forward kinematics and the joint Jacobian
  ik.py               the nominal closed-form IK of ABB spherical-wrist arms, confdata
  calibrated_ik.py    damped Newton on the calibrated model, from the nominal solution
  targets.py          TARGETS.csv (joint targets or TCP poses with confdata)
  apply.py            the compensation of each target, with its flags and problems
  plausibility.py     no correction a real robot could not need: the calibration's
                      parameters rule and each target's [plausible_correction]
  rapid.py            Compensated.mod (CONST jointtarget / robtarget per target)
  output.py           compensated.csv, Compensated.mod, compensation.json: all or none
  calibration_file.py the calibration with its digest and robot identity
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
