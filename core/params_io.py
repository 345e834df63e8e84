"""Load a parameter set from whatever a user names: a preset, a JSON file or an authors' file."""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import ValidationError

from core.errors import FormatError, ParameterError
from core.formats.authors_params import AuthorsFile, parse_authors_params
from core.model import Sample, YarnParams
from core.presets import PRESET_NAMES, load_preset_file

__all__ = ["load_params", "parse_params_json", "validation_message"]


def validation_message(exc: ValidationError) -> str:
    """One readable line naming the first offending field of a pydantic error.

    Parameters
    ----------
    exc : ValidationError
        The error.

    Returns
    -------
    str
        ``field: reason``.
    """
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "parameters"
    msg = err["msg"].removeprefix("Value error, ")
    return f"{where}: {msg}"


def parse_params_json(text: str | bytes, name: str = "parameters") -> YarnParams:
    """A parameter set from JSON text: bare, or the ``params`` of a larger object.

    Parameters
    ----------
    text : str or bytes
        The JSON text.
    name : str
        What the text is called in error messages.

    Returns
    -------
    YarnParams
        The validated parameters.

    Raises
    ------
    FormatError
        When the text is not JSON.
    ParameterError
        When the parameters are invalid.
    """
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"{name}: not valid JSON ({exc})") from None
    if isinstance(data, dict) and "params" in data and isinstance(data["params"], dict):
        data = data["params"]
    try:
        return YarnParams.model_validate(data)
    except ValidationError as exc:
        raise ParameterError(f"{name}: {validation_message(exc)}") from None


def load_params(spec: str | Path) -> tuple[YarnParams, Sample | None]:
    """The parameter set named by ``spec`` and, for authors' files, the sample it describes.

    Parameters
    ----------
    spec : str or Path
        A preset name (``cotton1`` ... ``silk2``), a JSON file of
        :class:`~core.model.YarnParams`, or an authors' parameter file.

    Returns
    -------
    params : YarnParams
        The parameters.
    sample : Sample or None
        The sample a preset or authors' file describes; None for JSON.

    Raises
    ------
    ParameterError
        When ``spec`` is neither a preset nor a file, or the parameters are invalid.
    FormatError
        When the file cannot be read as parameters.
    """
    spec = str(spec)
    if spec in PRESET_NAMES:
        f = load_preset_file(spec)
        return f.effective_params(), f.sample
    path = Path(spec)
    if not path.is_file():
        raise ParameterError(f"{spec!r} is neither a preset ({', '.join(PRESET_NAMES)}) nor a file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise FormatError(f"{spec}: not a text file") from None
    if text.lstrip().startswith("{"):
        return parse_params_json(text, spec), None
    f: AuthorsFile = parse_authors_params(text)
    return f.effective_params(), f.sample
