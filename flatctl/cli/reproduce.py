"""``flatctl reproduce``: the paper's experiment, every figure, the report (``python -m analysis paper``)."""

from .reports import report_verb

command = report_verb("reproduce", "paper", "Reproduce the paper: helix sweep, breaking points, figures, claims.")
