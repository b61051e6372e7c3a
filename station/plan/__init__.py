"""Pose plans: which poses to measure, and in which order.

  design       D-optimal plans inside the joint limits, cable range and workspace
               (`make_plan`, `PlanSettings`, `candidate_pool`)
  clearance    the cable kept clear of the robot's links (capsules)
  motion       move times and a collection's robot time (`MotionProfile`)
  order        the visiting order of least motion time
  reference    visits of a reference pose for the drift of the cable zero
  uncertainty  the predicted aligned 3D error of a plan
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
