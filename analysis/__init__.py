"""Report and benchmark scripts of flatctl: they import flatctl and write only ``reports/``.

``python -m analysis REPORT`` regenerates one report (``paper``, ``poles``, ``saturation``,
``validation``, ``minsnap``) or ``all`` of them; ``python -m analysis REPORT --help`` lists
its options.  Benchmarks: ``python -m analysis.benchmarks.NAME``.
"""
