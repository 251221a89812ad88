"""The closed-loop simulation (the only part that knows every other part) and its records."""

from .loop import Mission, load_field, run
from .results import Result

__all__ = ["Mission", "Result", "load_field", "run"]
