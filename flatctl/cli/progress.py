"""The progress bar of every long command (rich), or none with ``--quiet``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_bar"]


@contextmanager
def progress_bar(total: int, description: str, quiet: bool = False) -> Iterator[Callable[..., None]]:
    """A bar of ``total`` steps on stderr; yields ``advance(message=None)`` (a no-op with ``quiet``)."""
    if quiet:
        yield lambda message=None: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=False,
    ) as bar:
        task = bar.add_task(description, total=total)

        def advance(message: str | None = None) -> None:
            bar.update(task, advance=1, description=description if message is None else f"done: {message}")

        yield advance
