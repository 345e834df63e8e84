"""Request and response bodies of the API (pydantic v2)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from core.model import YarnParams
from core.render.material import FIBER_RADIUS_RANGE, check_colour
from store.models import JobState
from store.yarns import stored_params

__all__ = ["stored_params", "Text", "Colour", "LookOut", "YarnOut", "YarnPage", "YarnCreate", "YarnDerive",
           "JobOut", "JobPage", "UploadOut", "Health", "CheckOut", "MaterialCount", "MaterialPage",
           "YarnUpdate", "DraftPreview"]

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)
Name = Field(min_length=1, max_length=200)


def _storable(text: str) -> str:
    if "\x00" in text:
        raise ValueError("must not contain NUL characters")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ValueError(f"must be valid Unicode text (a lone surrogate {text[exc.start]!r} at "
                         f"character {exc.start} has no UTF-8 form)") from None
    return text


#: Text a user gives (names, notes): any characters but NUL and lone surrogates, which no
#: database stores.
Text = Annotated[str, AfterValidator(_storable)]


#: A yarn's own fiber colour: sRGB hex ``#rrggbb`` (answered in lower case).
Colour = Annotated[str, AfterValidator(check_colour), Field(description="sRGB hex #rrggbb",
                                                            examples=["#8a2b2b"])]
#: A yarn's own fiber radius, cm (:data:`core.render.material.FIBER_RADIUS_RANGE`).
FiberRadius = Annotated[float, Field(ge=FIBER_RADIUS_RANGE[0], le=FIBER_RADIUS_RANGE[1],
                                     description="fiber radius, cm")]


class LookOut(BaseModel):
    """How the yarn's fibers look (:func:`core.render.material.look_for`): the yarn's own colour
    and fiber radius where it has them, else its fiber class's; the rest is the class's."""

    colour: str = Field(description="sRGB hex #rrggbb")
    fiber_radius: float = Field(description="cm")
    longitudinal_roughness: float = Field(description="beta_m of the hair BSDF (Chiang et al. 2016)")
    azimuthal_roughness: float = Field(description="beta_n of the hair BSDF")
    scale_tilt: float = Field(description="cuticle scale angle, degrees")
    ior: float = Field(description="index of refraction")
    material_class: str = Field(description="cotton, rayon, silk or polyester: from the material, "
                                            "else the name")


class YarnOut(BaseModel):
    id: str
    name: str
    material: str | None
    notes: str
    colour: str | None = Field(description="the yarn's own fiber colour; null: its class's (see look)")
    fiber_radius: float | None = Field(description="the yarn's own fiber radius, cm; null: its class's")
    look: LookOut
    source: Literal["preset", "fit", "created", "derived"]
    owner_id: str | None = Field(description="key id of the owner; null for the presets")
    parent_id: str | None
    fit_job_id: str | None
    created_at: datetime
    params: Annotated[YarnParams | dict[str, Any], Field(
        union_mode="left_to_right",
        description="the parameter set; as stored, unchecked, when params_error is set")]
    params_error: str | None = Field(
        None, description="why the stored parameters are outside the bounds of this version "
                          "(a yarn written by an older one); null for a valid set")


class YarnPage(BaseModel):
    items: list[YarnOut]
    total: int
    limit: int
    offset: int


class MaterialCount(BaseModel):
    material: str = Field(description="the material, in lower case")
    yarns: int = Field(description="how many yarns of the library are of it")


class MaterialPage(BaseModel):
    items: list[MaterialCount]


class YarnCreate(BaseModel):
    model_config = _IN
    name: Text = Name
    material: Text | None = Field(default=None, max_length=100)
    notes: Text = Field(default="", max_length=10_000)
    colour: Colour | None = None
    fiber_radius: FiberRadius | None = None
    params: YarnParams


class YarnDerive(BaseModel):
    """An edited copy of a yarn (the paper's Fig. 17): ``scale`` multiplies fields, ``set``
    replaces them; for a flyaway distribution (``Normal``) a scale multiplies mean and std.
    Material, colour and fiber radius not given are the parent's."""

    model_config = _IN
    name: Text | None = Field(default=None, min_length=1, max_length=200)
    material: Text | None = Field(default=None, max_length=100)
    notes: Text | None = Field(default=None, max_length=10_000)
    colour: Colour | None = Field(default=None, description="sRGB hex #rrggbb (default: the parent's)")
    fiber_radius: FiberRadius | None = Field(default=None, description="fiber radius, cm (default: the "
                                                                       "parent's)")
    scale: dict[str, float] = Field(default_factory=dict, max_length=64,
                                    examples=[{"fiber_pitch": 0.1, "hair_density": 3}])
    set: dict[str, Any] = Field(default_factory=dict, max_length=64,
                                examples=[{"ellipse_x": 0.02, "ellipse_y": 0.01}])


class UploadOut(BaseModel):
    role: Literal["fibers", "ply_centers"]
    position: int
    name: str
    size: int
    sha256: str


class JobOut(BaseModel):
    id: str
    state: Literal[tuple(s.value for s in JobState)]
    stage: str | None
    progress: float
    attempts: int
    max_attempts: int
    yarn_id: str | None
    reason: str | None
    options: dict[str, Any]
    timings: dict[str, Any] | None
    report: dict[str, Any] | None
    warnings: list[str] = Field(default_factory=list, description=(
        "What the fit cannot vouch for, the report's warnings: a regeneration that does not "
        "reproduce the scan, a sample spanning under half a ply turn, pieces too short to show "
        "the loops (docs/fitting.md, \"Warnings\"). Empty when there are none or no report yet."))
    uploads: list[UploadOut]
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime


class JobPage(BaseModel):
    items: list[JobOut]
    total: int
    limit: int
    offset: int


class CheckOut(BaseModel):
    ok: bool
    detail: str


class Health(BaseModel):
    status: Literal["ok", "degraded", "down"]
    database: CheckOut
    broker: CheckOut
    worker: CheckOut
    blobs: CheckOut


class YarnUpdate(BaseModel):
    """A yarn's new name and/or notes; its parameters never change (derive a yarn for that)."""

    model_config = ConfigDict(extra="forbid")
    name: Text | None = Field(default=None, description="1 to 200 characters")
    notes: Text | None = Field(default=None, description="at most 10,000 characters")

    @model_validator(mode="before")
    @classmethod
    def _only_name_and_notes(cls, data: Any) -> Any:
        if isinstance(data, dict):
            other = sorted(set(data) - {"name", "notes"})
            if other:
                raise ValueError(f"only a yarn's 'name' and 'notes' can change, not {', '.join(other)} "
                                 "(a yarn's parameters never change; derive a yarn to edit them)")
        return data

    @field_validator("name")
    @classmethod
    def _name(cls, name: str | None) -> str | None:
        if name is not None and not name.strip():
            raise ValueError("a yarn's name cannot be empty")
        if name is not None and len(name) > 200:
            raise ValueError(f"a yarn's name has at most 200 characters, not {len(name)}")
        return name

    @field_validator("notes")
    @classmethod
    def _notes(cls, notes: str | None) -> str | None:
        if notes is not None and len(notes) > 10_000:
            raise ValueError(f"a yarn's notes have at most 10,000 characters, not {len(notes)}")
        return notes


class DraftPreview(BaseModel):
    """A parameter set and the options of its render (those of ``GET /yarns/{id}/preview.png``)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    params: YarnParams
    width: Annotated[int, Field(ge=16, le=1024, description="image width, pixels")] = 512
    height: Annotated[int, Field(ge=16, le=1024, description="image height, pixels")] = 256
    spp: Annotated[int, Field(ge=1, le=256, description="samples per pixel")] = 32
    length: Annotated[float, Field(gt=0, le=5.0, description="length of yarn shown, cm")] = 1.0
    seed: Annotated[int, Field(ge=0, le=2**32 - 1, description="generator and sampler seed")] = 0
    model: Annotated[str, Field(max_length=20,
                                description="fiber (Chiang et al. 2016) or principled")] = "fiber"
    material: Annotated[str, Field(max_length=20, description="cotton, rayon, silk or polyester")] = "cotton"
    color: Annotated[str | None, Field(max_length=20, description="fiber colour, #rrggbb")] = None
