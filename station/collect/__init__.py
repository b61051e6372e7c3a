"""The acquisition procedure and what it stands on.

  procedure  move, settle, sample, check, store, pose by pose (`Collector`,
             `CollectSettings`)
  events     what the procedure tells its subscribers (`CollectEvent`, payload types)
  sources    the protocols it reads and moves through (`LengthSource`, `JointSource`,
             `RobotMover`) and their driver-backed implementations
  outage     riding out a device outage (`HoldingSource`)
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
