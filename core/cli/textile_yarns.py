"""The yarns of a textile command (``textile``, ``render --textile``): which curve has which."""

from __future__ import annotations

import json
import os
from pathlib import Path

from core.errors import ParameterError

__all__ = ["textile_yarns", "curve_yarns", "yarn_colors"]


def textile_yarns(spec: str, given: list[str] | None,
                  yarn_id: str | None = None) -> tuple[dict, dict[str, str], str]:
    """The yarns of the command: every ``--yarn NAME=PARAMS`` and PARAMS.

    Parameters
    ----------
    spec : str
        PARAMS: a ``--yarn`` name, or a preset or parameter file of its own.
    given : list of str or None
        The ``--yarn`` values, ``NAME=PARAMS`` each.
    yarn_id : str, optional
        PARAMS' id (``--yarn-id``); by default its name (a preset's, or a file's without extension).

    Returns
    -------
    params : dict of str to YarnParams
        Each yarn id's parameters.
    sources : dict of str to str
        Each yarn id's PARAMS as given (its fiber class is read from it).
    default_id : str
        PARAMS' yarn id.

    Raises
    ------
    ParameterError
        A ``--yarn`` not ``NAME=PARAMS``, a name given twice, or PARAMS with a ``--yarn``'s id.
    """
    from core.params_io import load_params  # numerical code: not loaded to build the parser

    params, sources = {}, {}
    for value in given or []:
        name, sep, source = value.partition("=")
        if not sep or not name or not source:
            raise ParameterError(f"--yarn takes NAME=PARAMS (a preset or parameter file), not {value!r}")
        if name in params:
            raise ParameterError(f"--yarn {name} is given twice")
        params[name], sources[name] = load_params(source)[0], source
    if spec in params:
        return params, sources, spec
    default_id = yarn_id or Path(spec).name.split(".")[0]
    if default_id in params:
        raise ParameterError(f"PARAMS {spec!r} has the id {default_id!r} of a --yarn; give another "
                             "--yarn-id or name that --yarn as PARAMS")
    params[default_id], sources[default_id] = load_params(spec)[0], spec
    return params, sources, default_id

def curve_yarns(n: int, default_id: str, mapping: str | None, params: dict) -> list[str]:
    """The yarn of every curve: ``default_id``, but where ``--curve-yarns`` names another.

    Parameters
    ----------
    n : int
        The number of curves.
    default_id : str
        PARAMS' yarn id.
    mapping : str or None
        ``--curve-yarns``: a JSON object curve index -> yarn name, or a file of one (as the
        service's ``yarns``).
    params : dict
        The yarns by id (:func:`textile_yarns`).

    Returns
    -------
    list of str
        Every curve's yarn id.

    Raises
    ------
    ParameterError
        Not JSON, not an object, an index out of range or an unknown yarn.
    """
    per_curve = [default_id] * n
    if not mapping:
        return per_curve
    text = mapping
    if not mapping.lstrip().startswith("{") and os.path.isfile(mapping):
        with open(mapping, encoding="utf-8") as fh:
            text = fh.read()
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise ParameterError(f"--curve-yarns: not JSON, nor a file of it ({exc})") from None
    if not isinstance(obj, dict):
        raise ParameterError("--curve-yarns: a JSON object of curve index -> yarn name")
    for k, v in obj.items():
        if not (k.isascii() and k.isdigit() and int(k) < n):
            raise ParameterError(f"--curve-yarns: {k[:40]!r} is not a curve index (the file has {n} curves, "
                                 f"0..{n - 1})")
        if v not in params:
            raise ParameterError(f"--curve-yarns: curve {k}: no yarn {v!r} (yarns: {', '.join(params)})")
        per_curve[int(k)] = v
    return per_curve


def yarn_colors(given: list[str] | None, params: dict) -> dict[str, str]:
    """``--yarn-color NAME=#RRGGBB`` values by yarn id.

    Parameters
    ----------
    given : list of str or None
        The values.
    params : dict
        The yarns by id (:func:`textile_yarns`).

    Returns
    -------
    dict of str to str
        Each named yarn's colour, as given (the render options check it).

    Raises
    ------
    ParameterError
        A value not ``NAME=COLOUR``, or a name of no yarn.
    """
    colors = {}
    for value in given or []:
        name, sep, color = value.partition("=")
        if not sep or not name or not color:
            raise ParameterError(f"--yarn-color takes NAME=#RRGGBB, not {value!r}")
        if name not in params:
            raise ParameterError(f"--yarn-color {value}: no yarn {name!r} (yarns: {', '.join(params)})")
        colors[name] = color
    return colors
