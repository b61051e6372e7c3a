"""A flying collection and its calibration, step by step (docs/flying.md):

  pipeline    `station run --sim --flying`: plan, fly the virtual cell, identify, check
  flight      fly the virtual cell into DIR/flying.h5 block by block, and restart a flight
  collection  `station collect --flying`: a flight through the cell's devices
  identify    the clock offset, the sensor's lag and the calibration from a stored flight
"""
