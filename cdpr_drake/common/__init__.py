"""What every part uses and none is about robots: errors, input checks, signals, files, progress.

* :mod:`~cdpr_drake.common.errors`: the package's exceptions, one per kind of mistake;
* :mod:`~cdpr_drake.common.input_checks`: checking and parsing user input (numbers in text,
  arrays in range, YAML with bounded size) into one clear error;
* :mod:`~cdpr_drake.common.interrupts`: signals turned into a clean stop;
* :mod:`~cdpr_drake.common.files`: atomic writes and staged output folders;
* :mod:`~cdpr_drake.common.progress`: progress bars.
"""
