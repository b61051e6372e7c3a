"""Configuration: what a cell is and what a session records about its cell and run.

  cell     the cell configuration TOML (`CellConfig`, `load_config`): devices, geometry,
           tolerances, workspace, collection and the virtual cell's [sim]
  session  what a session file records about its cell and run (`SessionConfig`), read
           from every layout written so far
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
