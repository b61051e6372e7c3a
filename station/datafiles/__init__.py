"""Pose files by type: a RobotCali-layout CSV or an HDF5 session, and the robot they
belong to. Its own package so that neither the pose data (`station.model.data`) nor the
session store (`station.session`) imports the other's front door.

  poses     `load_poses(path)`, `is_session_path(path)`
  identity  `robot_identity(path)`: the serial and controller a file records
"""
