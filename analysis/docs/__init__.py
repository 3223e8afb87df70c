"""flatctl's documentation site: Sphinx sources (``conf.py``, the user guide, the gallery's scripts in
``examples/``) and the build command ``python -m analysis.docs --out DIR``.

The API reference is generated at build time from the ``__all__`` of every public module of
flatctl (:func:`analysis.docs.api.public_modules`), so it cannot miss an object.
"""
