"""The paper's nine fitted yarns (Table 2), as the authors shipped them.

The files are the authors' parameter files from the public repository
anthonymansur/yarn-rendering (MIT licence); see ``tests/data/PROVENANCE.md``.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

from core.errors import ParameterError
from core.formats.authors_params import AuthorsFile, parse_authors_params
from core.model import YarnParams

__all__ = ["PRESET_NAMES", "load_preset", "load_preset_file", "preset_names"]

PRESET_NAMES = ("cotton1", "cotton2", "polyester1", "rayon1", "rayon2", "rayon3", "rayon4",
                "silk1", "silk2")


def preset_names() -> tuple[str, ...]:
    """The names of the nine presets.

    Returns
    -------
    tuple of str
        :data:`PRESET_NAMES`.
    """
    return PRESET_NAMES


@cache
def load_preset_file(name: str) -> AuthorsFile:
    """The authors' parameter file of preset ``name`` (with its sample).

    Parameters
    ----------
    name : str
        One of :data:`PRESET_NAMES`.

    Returns
    -------
    AuthorsFile
        The parsed file.

    Raises
    ------
    ParameterError
        When ``name`` is not a preset.
    """
    if name not in PRESET_NAMES:
        raise ParameterError(f"unknown preset {name!r}; the presets are {', '.join(PRESET_NAMES)}")
    text = resources.files(__package__).joinpath(f"{name}.txt").read_text()
    return parse_authors_params(text)


def load_preset(name: str) -> YarnParams:
    """The fitted parameter set of preset ``name`` (cotton1 ... silk2).

    Parameters
    ----------
    name : str
        One of :data:`PRESET_NAMES`.

    Returns
    -------
    YarnParams
        The preset's parameters.
    """
    return load_preset_file(name).effective_params()
