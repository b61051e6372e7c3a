"""The records rule's old home: its names now live in `station.inputs.records` (kept here
so that code written against this module goes on working)."""

from station.inputs.records import (
    ARCHIVE_FOLDER,
    add_force_option,
    archive,
    archived_line,
    refuse_existing,
)

__all__ = ["ARCHIVE_FOLDER", "add_force_option", "archive", "archived_line", "refuse_existing"]
