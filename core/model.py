"""The procedural yarn model: one validated parameter set (Table 1 of the paper).

Zhao, Luan and Bala, "Fitting Procedural Yarn Models for Realistic Cloth
Rendering", SIGGRAPH 2016. Lengths are centimetres; pitches are lengths per
full turn and carry the twist direction in their sign.

Semantics follow the authors' generator (see ``docs/model.md``):

* the ``K`` ply centres sit at ``R_ply / 2`` from the yarn axis;
* ``e_Y`` (``ellipse_y``) lies along the radial direction yarn axis -> ply
  centre and ``e_X`` (``ellipse_x``) along the tangent;
* flyaway densities are counts per unit length **per ply**;
* every flyaway shape quantity is a normal distribution whose ``std`` is the
  spread of what is actually drawn (the authors' file scales its sigmas by
  0.75 and 0.5 at draw time; :mod:`core.formats.authors_params` folds those
  factors in on read and undoes them on write).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

__all__ = ["Normal", "YarnParams", "Sample", "sample_steps", "json_schema", "write_json_schema",
           "flyaway_bound_problem", "MAX_PLIES", "MAX_FIBERS_PER_PLY", "MAX_SAMPLE_LENGTH"]

MAX_PLIES = 16
MAX_FIBERS_PER_PLY = 5000
MAX_SAMPLE_LENGTH = 1e5  # cm: the longest straight sample
MAX_RADIUS = 10.0  # cm; a yarn thicker than 20 cm is not a yarn
MIN_PITCH = 1e-4  # cm per turn; below this the helix is a blur of vertices
MAX_PITCH = 1e6
MAX_FLYAWAY_ANGLE = 100.0  # radians; a hair wound more than 16 turns about its ply is not a hair

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

Length = Annotated[float, Field(gt=0.0, le=MAX_RADIUS)]
Pitch = Annotated[float, Field(ge=-MAX_PITCH, le=MAX_PITCH)]


class Normal(BaseModel):
    """A normal distribution ``N(mean, std^2)`` of one flyaway shape quantity."""

    model_config = _STRICT

    mean: float
    std: float = Field(ge=0.0)


#: Flyaway shapes (Sec. 4.3, Eq. 11): the largest magnitude of a mean or a spread, its unit
#: and why nothing beyond it is physical.
_FLYAWAY_BOUNDS = {
    "loop_max_radius": (MAX_RADIUS, "cm", "a loop cannot reach beyond the largest yarn radius"),
    "hair_min_radius": (MAX_RADIUS, "cm", "a hair cannot leave beyond the largest yarn radius"),
    "hair_span_radius": (MAX_RADIUS, "cm", "a hair cannot reach beyond the largest yarn radius"),
    "hair_span_z": (MAX_RADIUS, "cm", "a hair cannot run along the yarn further than the largest "
                                      "yarn radius"),
    "hair_span_theta": (MAX_FLYAWAY_ANGLE, "rad", "a hair cannot wind more than 16 turns about "
                                                  "its ply"),
}


def flyaway_bound_problem(name: str, value: Normal) -> str | None:
    """Why ``value`` cannot be the flyaway shape ``name`` of :class:`YarnParams`, or None if it can.

    Parameters
    ----------
    name : str
        A flyaway shape field (``loop_max_radius``, ``hair_min_radius``, ``hair_span_radius``,
        ``hair_span_z`` or ``hair_span_theta``; Sec. 4.3, Eq. 11).
    value : Normal
        Its distribution.

    Returns
    -------
    str or None
        The bound its mean or spread exceeds, with the bound's reason.
    """
    limit, unit, why = _FLYAWAY_BOUNDS[name]
    for part in ("mean", "std"):
        x = getattr(value, part)
        if abs(x) > limit:
            return f"{part} = {x:g} {unit} exceeds {limit:g} {unit} in magnitude: {why}"
    return None


#: Why each scalar parameter has the bounds its field gives (quoted when a value is refused).
_SCALAR_BOUNDS = {
    "plies": f"a yarn has 1 to {MAX_PLIES} plies; more make a rope or a cable",
    "fibers_per_ply": f"a ply has 1 to {MAX_FIBERS_PER_PLY} fibers; more make a tow",
    "ply_radius": f"a yarn has a radius, and one over {MAX_RADIUS:g} cm makes no yarn",
    "ply_pitch": f"a twist of less than one turn per {MAX_PITCH:g} cm is none",
    "ellipse_x": f"a ply has a width, and one over {2 * MAX_RADIUS:g} cm makes no ply",
    "ellipse_y": f"a ply has a width, and one over {2 * MAX_RADIUS:g} cm makes no ply",
    "density_epsilon": "the density floor of Eq. 1 is a share of the centre's density, 0 to 1/2",
    "density_beta": "a fall-off (Eq. 1) is not negative, and one over 100 puts every fiber at the centre",
    "fiber_pitch": f"a twist of less than one turn per {MAX_PITCH:g} cm is none",
    "migration_min": "migration radii are relative to the ply radius, 0 to 1 (Eq. 3)",
    "migration_max": "migration radii are relative to the ply radius, 0 to 1 (Eq. 3)",
    "migration_frequency": "a cycle count is not negative, and over 1000 per turn is noise (Eq. 3)",
    "loop_density": "a count per cm is not negative, and over 10^4 loops per cm per ply is a felt",
    "hair_density": "a count per cm is not negative, and over 10^4 hairs per cm per ply is a felt",
}


class YarnParams(BaseModel):
    """Every parameter of the procedural yarn model (Table 1).

    Each field's description carries the paper's symbol and equation.
    """

    model_config = _STRICT

    plies: int = Field(ge=1, le=MAX_PLIES, description="K: number of plies per yarn.")
    fibers_per_ply: int = Field(
        ge=1, le=MAX_FIBERS_PER_PLY, description="m: number of regular fibers per ply."
    )
    ply_radius: Length = Field(
        description="R_ply: yarn radius; ply centres sit at R_ply/2 from the yarn axis (Eq. 5)."
    )
    ply_pitch: Pitch = Field(
        description="alpha_ply: ply twist pitch, length per turn; the sign is the direction (Eq. 4)."
    )
    ellipse_x: Length = Field(
        description="e_X: ply cross-section semi-axis along the tangent direction (Eq. 4)."
    )
    ellipse_y: Length = Field(
        description="e_Y: ply cross-section semi-axis along the radial direction (Eq. 4)."
    )
    density_epsilon: float = Field(
        ge=0.0, le=0.5, description="epsilon: floor of the cross-sectional fiber density (Eq. 1)."
    )
    density_beta: float = Field(
        ge=0.0, le=100.0, description="beta: fall-off of the cross-sectional fiber density (Eq. 1)."
    )
    fiber_pitch: Pitch = Field(
        description="alpha: fiber twist pitch inside a ply, length per turn, signed (Eq. 2)."
    )
    migration_min: float = Field(
        ge=0.0, le=1.0, description="R_min: smallest relative fiber radius under migration (Eq. 3)."
    )
    migration_max: float = Field(
        gt=0.0, le=1.0, description="R_max: largest relative fiber radius under migration (Eq. 3)."
    )
    migration_frequency: float = Field(
        ge=0.0, le=1000.0, description="s: migration cycles per fiber turn (Eq. 3)."
    )
    loop_density: float = Field(
        ge=0.0, le=1e4, description="rho_loop: loop flyaways per unit length per ply (Sec. 4.3)."
    )
    hair_density: float = Field(
        ge=0.0, le=1e4, description="rho_hair: hair flyaways per unit length per ply (Sec. 4.3)."
    )
    loop_max_radius: Normal = Field(description="R_loop_max: peak radius of a loop flyaway.")
    hair_min_radius: Normal = Field(description="R_hair_min: radius where a hair leaves (Eq. 11).")
    hair_span_radius: Normal = Field(description="R_hair_span: radial extent of a hair (Eq. 11).")
    hair_span_z: Normal = Field(description="z_hair_span: axial extent of a hair (Eq. 11).")
    hair_span_theta: Normal = Field(
        description="theta_hair_span: angular extent of a hair, radians (Eq. 11)."
    )

    @field_validator(*_SCALAR_BOUNDS, mode="wrap")
    @classmethod
    def _say_why(cls, value, handler, info):
        """A value out of a field's bounds is refused with the physical reason for them."""
        try:
            return handler(value)
        except ValidationError as exc:
            err = exc.errors()[0]
            if not err["type"].startswith(("greater_than", "less_than")):
                raise
            raise ValueError(f"{err['msg']}: {_SCALAR_BOUNDS[info.field_name]}") from None

    @field_validator(*_FLYAWAY_BOUNDS, mode="after")
    @classmethod
    def _check_flyaway_bounds(cls, value: Normal, info) -> Normal:
        problem = flyaway_bound_problem(info.field_name, value)
        if problem:
            raise ValueError(problem)
        return value

    @model_validator(mode="after")
    def _check_consistency(self) -> YarnParams:
        if self.migration_min > self.migration_max:
            raise ValueError(
                f"migration_min (R_min = {self.migration_min}) must not exceed "
                f"migration_max (R_max = {self.migration_max})"
            )
        for name in ("ply_pitch", "fiber_pitch"):
            if abs(getattr(self, name)) < MIN_PITCH:
                raise ValueError(
                    f"{name} must be a nonzero pitch of at least {MIN_PITCH} cm per turn "
                    f"in magnitude, got {getattr(self, name)}"
                )
        return self

    # -- derived quantities -------------------------------------------------------------
    @property
    def balanced_radius(self) -> float:
        """b = sqrt(e_X e_Y): the radius of the circular ply the fibers are laid out in."""
        return math.sqrt(self.ellipse_x * self.ellipse_y)

    def to_json(self, indent: int | None = 2) -> str:
        """The parameters as JSON.

        Parameters
        ----------
        indent : int or None
            Indentation; None for one line.

        Returns
        -------
        str
            The JSON text.
        """
        return self.model_dump_json(indent=indent)

    @classmethod
    def from_json(cls, text: str | bytes) -> YarnParams:
        """Parameters read from JSON, validated.

        Parameters
        ----------
        text : str or bytes
            The JSON text of one parameter set.

        Returns
        -------
        YarnParams
            The parameters.
        """
        return cls.model_validate_json(text)

    def replace(self, **changes) -> YarnParams:
        """A validated copy with some fields changed.

        Parameters
        ----------
        **changes
            New values by field name.

        Returns
        -------
        YarnParams
            The copy.
        """
        data = self.model_dump()
        data.update(changes)
        return YarnParams.model_validate(data)


class Sample(BaseModel):
    """A straight sample of yarn to generate: its length along z and vertex spacing.

    The vertices of a regular fiber sit at ``z_k = spacing * (k - n/2)``,
    ``k = 0 .. n-1`` with ``n = ceil(length / spacing)``, as in the authors'
    generator, so the sample is centred on ``z = 0``.
    """

    model_config = _STRICT

    length: float = Field(gt=0.0, le=MAX_SAMPLE_LENGTH, description="Sample length along z, cm.")
    spacing: float = Field(default=0.01, gt=1e-5, le=10.0, description="Vertex spacing along z.")

    @property
    def steps(self) -> int:
        """n: vertices per regular fiber (:func:`sample_steps`)."""
        return int(sample_steps(self.length, self.spacing))

    @property
    def z_range(self) -> tuple[float, float]:
        return (-0.5 * self.length, 0.5 * self.length)


def sample_steps(length, spacing: float) -> np.ndarray:
    """n, the vertices per regular fiber of samples of ``length`` at ``spacing``:
    ``max(2, ceil(length / spacing - 1e-9))`` (:attr:`Sample.steps` of each).

    Parameters
    ----------
    length : float or ndarray
        The samples' lengths.
    spacing : float
        Their vertex spacing.

    Returns
    -------
    ndarray of int64
        n of each length (0-d for a number).
    """
    return np.maximum(np.ceil(np.asarray(length, np.float64) / spacing - 1e-9), 2).astype(np.int64)


def json_schema() -> dict:
    """The published JSON Schema of :class:`YarnParams`.

    Returns
    -------
    dict
        The schema.
    """
    schema = YarnParams.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://yarnfit.org/schema/yarn-params.schema.json"
    return schema


SCHEMA_PATH = Path(__file__).parent / "schema" / "yarn-params.schema.json"


def write_json_schema(path: Path = SCHEMA_PATH) -> None:
    """Write :func:`json_schema` as indented JSON: the published schema file, regenerated.

    ``tests/core/test_model.py`` fails while the file in the repository differs
    from :func:`json_schema`; after a change to :class:`YarnParams` run
    ``python -c "from core.model import write_json_schema; write_json_schema()"``.

    Parameters
    ----------
    path : Path
        Where to write; default :data:`SCHEMA_PATH`,
        ``core/schema/yarn-params.schema.json``. Its folder is created if missing.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_schema(), indent=2) + "\n")
