"""Exports of the robot model for other tools: `urdf.py` writes the nominal or calibrated
URDF (`station urdf`) in the ROS-Industrial frame names. No I/O beyond the file written;
nothing in the station reads these back."""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
