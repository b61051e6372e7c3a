"""A flying collection and its calibration, step by step (docs/collection.md, "Flying"):

  pipeline    `station run --sim --flying`: plan, fly the virtual cell, identify, check
  flight      fly the virtual cell into DIR/flying.h5 block by block, and restart a flight
  collection  `station collect --flying`: a flight through the cell's devices
  identify    the clock offset, the sensor's lag and the calibration from a stored flight

Lazy (drivers/lazy_face.py): `steps.flying.identify` loads that module on first use.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__, {}, ("collection", "flight", "identify", "pipeline"))
