"""Studies: batched simulation campaigns whose reports live under ``reports/``.

Each study is a module with a typed specification, a ``run`` function returning a typed
result, and a report writer; the ``flatctl`` CLI and the thin ``analysis/`` scripts call
them.  Import the study module you need (``flatctl.studies.saturation``).
"""
