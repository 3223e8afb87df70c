"""Optional extras of flatctl (``derive``, ``dask``, ``mujoco``, ``dev``): how to install one.

flatctl is installed from its source checkout (it is not on a package registry), so the
hint is the checkout's own command, with the environment of the README's set-up commands.
"""

from __future__ import annotations

__all__ = ["install_hint"]


def install_hint(extra: str) -> str:
    """The command that installs the optional ``extra`` into the README's environment.

    Parameters
    ----------
    extra : str
        An optional extra of flatctl (``derive``, ``dask``, ``mujoco``, ``dev``, ``docs``).

    Returns
    -------
    str
        The hint, naming the checkout's command (flatctl is installed from its source checkout).
    """
    return f'from the flatctl checkout: .venv/bin/python -m pip install -c .ci/constraints.txt -e ".[{extra}]"'
