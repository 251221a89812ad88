"""Shared test settings: property-based tests draw the same examples on every run, so the suite
is a function of the code (a failure found once is found again, CI does not flicker)."""

from hypothesis import settings

settings.register_profile("nbtrack", derandomize=True, print_blob=True)
settings.load_profile("nbtrack")
