"""``python -m analysis.docs --out DIR``: build flatctl's documentation site (HTML) into DIR.

The build runs Sphinx with warnings as errors and nitpicky references (every reference into
flatctl must resolve), generates the API reference from the docstrings of every public object
and executes the gallery's examples.  DIR is written only if it is new, empty, or holds a
previous docs build (flatctl's report marker, kind ``docs``); Sphinx's intermediate files go to
a temporary folder.  Needs the ``docs`` extra.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

#: The Sphinx source folder (this package).
SOURCE = Path(__file__).resolve().parent


def _missing_extra() -> str | None:
    import importlib.util

    for module in ("sphinx", "furo", "numpydoc", "sphinx_gallery"):
        if importlib.util.find_spec(module) is None:
            return module
    return None


def build(out: Path, quiet: bool = False) -> Path:
    """Build the HTML site into ``out`` (a folder claimed as a ``docs`` report); return its index page.

    Parameters
    ----------
    out : Path
        The output folder: new, empty, or a previous docs build.
    quiet : bool
        Only warnings and errors on the terminal.

    Returns
    -------
    Path
        ``out / "index.html"``.

    Raises
    ------
    flatctl.cli.errors.BadInput
        If ``out`` may not be written.
    flatctl.cli.errors.EnvironmentFailure
        If the docs extra is missing, or Sphinx fails (a warning is an error).
    """
    import tempfile

    from analysis._report import write_report
    from flatctl.cli.errors import EnvironmentFailure
    from flatctl.extras import install_hint

    missing = _missing_extra()
    if missing is not None:
        raise EnvironmentFailure(f"{missing} is not installed; install the docs extra {install_hint('docs')}")
    with write_report(Path(out), "docs") as staging:
        import shutil

        from sphinx.cmd.build import build_main

        from analysis.docs.api import write_pages

        with tempfile.TemporaryDirectory(prefix="flatctl-docs-") as work, staging() as tmp:
            # the sources are copied: the generated API pages and the executed gallery are written
            # beside the copy, never into the checkout
            src = Path(work) / "src"
            shutil.copytree(SOURCE, src, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            write_pages(src / "api")
            args = ["-b", "html", "-W", "--keep-going", "-n", "-E", "-d", str(Path(work) / "doctrees")]
            args += ["-q"] if quiet else []
            code = build_main([*args, str(src), str(tmp)])
            if code != 0:
                raise EnvironmentFailure(f"the docs build failed (sphinx exit {code}; every warning is an error)")
            (Path(tmp) / ".buildinfo").unlink(missing_ok=True)  # holds a build hash, not content
    return Path(out) / "index.html"


@click.command("docs", context_settings={"help_option_names": ["-h", "--help"]})
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    required=True,
    help="Folder for the HTML site. Written only if new, empty, or holding a previous docs build.",
)
@click.option("--quiet", is_flag=True, help="Only warnings and errors.")
@click.option("--debug", is_flag=True, help="Show the traceback of an error.")
def command(out: Path, quiet: bool, debug: bool) -> None:
    """Build flatctl's documentation site (user guide, API reference, executed gallery) into OUT."""
    from analysis._report import run_command

    index = run_command(debug, lambda: build(out, quiet))
    click.echo(f"docs: {index}")


if __name__ == "__main__":
    command(sys.argv[1:], prog_name="python -m analysis.docs")
