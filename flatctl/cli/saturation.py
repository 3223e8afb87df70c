"""``flatctl saturation``: the rotor-saturation study and its report (``python -m analysis saturation``)."""

from .reports import report_verb

command = report_verb("saturation", "saturation", "Breaking point against s_max, allocation and rotor kind.")
