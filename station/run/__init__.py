"""The cell-and-run layer under both front ends (the CLI's `commands/` and the TUI):
every step built once. Each step takes one request object that holds every option a
front end offers, so the CLI and the TUI asking the same thing get the same result.

  plan        the plan step (`PlanRequest`, `cell_plan`, `plan_from_file`)
  collection  one collection run (`CollectionRun`: new, or resumed after its checks;
              `collect_session` opens the devices, or runs on ones given: `OpenCell`)
  identify    the identify step on a pose file (`IdentifyRequest`, `identify_session`)
  evaluate    a calibration applied to new poses, no refitting (`evaluate_poses`)
  validate    a validation run on fresh poses (`ValidationRequest`, `run_validation`)
  check       a drift check's run (`CheckRequest`, `run_check`, also on devices already open)
  compensate  a calibration applied to robot targets: a preview, then the files
              (`compensate_targets`, `write_compensation`)
  certify     write a certificate and record it in the history (`CertifyRequest`)
  history     a robot's certificates and checks, the current one, rollback (`robot_history`)
  pipeline    plan -> collect -> identify -> certify (what `station run` does)
  geometry    which robot and hook offset identification uses for a data file
  devices     opening the cell's devices, one at a time or all together
  probe       one reading of one device with command-line options (read-indicator, ...)
  sim_cell    the virtual cell started for a configuration, the devices opened on it

The front ends only ask and show.
"""
