"""Small I/O helpers shared by the commands: atomic file writes, room checks."""

from curiosity.io.atomic import atomic_output, ensure_room, make_parent

__all__ = ["atomic_output", "ensure_room", "make_parent"]
