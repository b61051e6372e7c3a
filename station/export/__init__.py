"""Exports of the robot model for other tools: `urdf.py` writes the nominal or calibrated
URDF (`station urdf`) in the ROS-Industrial frame names. No I/O beyond the file written;
nothing in the station reads these back."""
