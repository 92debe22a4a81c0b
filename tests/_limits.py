"""Limits shared by the tests."""

# the learner loop's time limit in tests (s): a safety stop far beyond any run, so that a loaded
# machine (two xdist workers, other jobs) never changes a verdict; the loop decides by counts
SAFETY_STOP = 900.0
