"""Analysis of recorded sessions: the study's tables, figures and trust decision.

:func:`trustlab.analysis.folder.analyze` reads a results folder of this project, the study's
``Data/`` folder of pickles or its successor's, and writes ``summary.json``, ``report.md`` and
``figures/*.png``; the other modules are its parts (the study's data, the comparison with the
paper, the report, the figures, the robot-robot study's conditions).
"""
