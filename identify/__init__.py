"""bilatune.identify: the rig identified from its own records (issue 17). Imports models/ only."""

from .master import master

__all__ = ["master"]
