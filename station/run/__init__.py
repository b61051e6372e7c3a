"""The cell-and-run layer under both front ends (the CLI's `commands/` and the TUI):
every step built once.

  plan        the plan step (`cell_plan`)
  collection  one collection run (`CollectionRun`: new, or resumed after its checks)
  identify    the identify step on a pose file (`identify_session`)
  validate    a validation run on fresh poses (`run_validation`)
  check       a drift check's run (`run_check`, also on devices already open)
  certify     write a certificate and record it in the history (`certify`)
  compensate  a calibration applied to targets: preview, then the files (`preview_compensation`)
  history     a robot's certificates and checks, the current one, rollback (`robot_history`)
  pipeline    plan -> collect -> identify -> certify (what `station run` does)
  geometry    which robot and hook offset identification uses for a data file
  devices     opening the cell's devices, one at a time or all together
  sim_cell    the virtual cell started for a configuration, the devices opened on it

The front ends only ask and show.
"""
