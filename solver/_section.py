"""Result sections (``models._section``: the simulator's results are sections too)."""

from ..models._section import Section, clean, out, section, values

__all__ = ["Section", "clean", "out", "section", "values"]
