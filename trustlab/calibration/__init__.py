"""The calibration of the simulated robot to the study's recorded sessions (``trustlab calibrate``)."""

#: the search's default trials: with its rechecks and the report's protocols, a calibration on
#: the study's scene stays under 30 minutes on the 2-core machine (docs/calibration.md)
DEFAULT_TRIALS = 70
