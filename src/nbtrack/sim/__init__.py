"""The closed-loop simulation (the only part that knows every other part) and its records."""

from .loop import Mission, RunInterrupted, load_field, resume, run
from .results import Result

__all__ = ["Mission", "Result", "RunInterrupted", "load_field", "resume", "run"]
