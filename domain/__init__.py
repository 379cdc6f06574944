"""The domain: the learner and its step, the caregiver's learner, the seed tree, run records,
metrics and statistics, the domain's errors. Plain Python and numpy: no HTTP, no service, no
robot; everything else in the project is built on it."""
