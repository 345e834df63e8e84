"""Edited copies of a parameter set, as in the paper's Fig. 17 (twist x10, flyaways x3,
a flatter ellipse): ``scale`` multiplies fields, ``set`` replaces them."""

from __future__ import annotations

import math
from typing import Any

from pydantic import ValidationError

from api.errors import ApiError
from core.model import Normal, YarnParams
from core.params_io import validation_message

__all__ = ["apply_edits"]

_INT_FIELDS = {"plies", "fibers_per_ply"}


def _scaled(name: str, value: Any, factor: float) -> Any:
    if not math.isfinite(factor):
        raise ApiError(422, "invalid", f"scale.{name}: the factor must be a finite number",
                       f"scale.{name}")
    if isinstance(value, Normal):
        scaled = {"mean": value.mean * factor, "std": value.std * abs(factor)}
        product = max(abs(scaled["mean"]), scaled["std"])
    else:
        scaled = product = value * factor
    if not math.isfinite(product):
        raise ApiError(422, "invalid", f"scale.{name}: {value} x {factor:g} is beyond any finite "
                       "number", f"scale.{name}")
    return round(scaled) if name in _INT_FIELDS else scaled


def apply_edits(params: YarnParams, scale: dict[str, float], set_: dict[str, Any]) -> YarnParams:
    """``params`` with ``scale`` (field -> factor) then ``set`` (field -> value) applied,
    validated as a whole; an unknown field or an invalid result is a 422 naming the field."""
    fields = YarnParams.model_fields
    for group, edits in (("scale", scale), ("set", set_)):
        for name in edits:
            if name not in fields:
                raise ApiError(422, "invalid", f"{group}.{name}: not a parameter of the yarn model; "
                               f"the parameters are {', '.join(fields)}", f"{group}.{name}")
    if not scale and not set_:
        raise ApiError(422, "invalid", "give at least one edit in 'scale' or 'set'", "scale")
    data = params.model_dump()
    for name, factor in scale.items():
        data[name] = _scaled(name, getattr(params, name), factor)
    data.update(set_)
    try:
        return YarnParams.model_validate(data)
    except ValidationError as exc:
        loc = exc.errors()[0]["loc"]
        field = ".".join(str(p) for p in loc) or None
        raise ApiError(422, "invalid", f"the edited parameters are invalid: {validation_message(exc)}",
                       field) from None
