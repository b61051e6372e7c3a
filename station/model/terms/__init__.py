"""Non-geometric term families of the cable model: compliance, backlash, sensor scale, exit.

`families` defines each family (its physical parameterisation and prior), `termset` the
families of one calibration and their inputs, `model` the cable model that applies them
(`cable_model`), `statics` the joint torques compliance needs, `select` the `auto` choice.
"""
