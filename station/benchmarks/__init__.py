"""Benchmarks of the identification engine, shared by `station bench` and `make bench`.

`paper`: the paper's Table II (Li, Li & Luo) re-run on the same data with every method.
`speed`: identification time of our estimators beside scipy.optimize.least_squares with
finite-difference Jacobians on the same problem. `synthetic`: poses from known true
parameters for the speed runs. Figures, never pass/fail: the tests check behaviour.
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
