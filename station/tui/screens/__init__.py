"""One module per screen of the operator TUI, loaded on first use (PEP 562,
drivers/lazy_face.py): the app imports this face at its top and opens
`screens.setup.SetupScreen()`, so a screen's module, and what it needs, loads when the
screen is first shown."""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
