"""One module per `station` subcommand (or subcommand group).

Each module defines `register(subparsers)`, which adds its parser(s) and sets
`run=<callable(args) -> int>` as the default. Registration must be cheap: a module imports
its steps at its top through the lazy package faces (`from station import run as steps`,
`from station import model`), so nothing heavy loads until a command runs
(tests/unit/test_start_up.py); the few imports left inside functions say why on their line.
`station.cli` discovers the modules, so adding a command is adding a file here.
"""
