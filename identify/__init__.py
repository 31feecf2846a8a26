"""bilatune.identify: the rig identified from its own records (issue 17). Imports models/ only."""

from .master import master
from .stage import stage

__all__ = ["master", "stage"]
