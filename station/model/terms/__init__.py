"""Non-geometric term families of the cable model: compliance, backlash, sensor scale, exit.

`families` defines each family (its physical parameterisation and prior), `termset` the
families of one calibration and their inputs, `model` the cable model that applies them
(`cable_model`), `statics` the joint torques compliance needs, `select` the `auto` choice.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
