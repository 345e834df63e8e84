"""The authors' parameter file (the ``key: value`` text their generator reads).

Reading is strict: every key the authors' generator consumes must be present
and well formed, or :class:`~core.errors.FormatError` names the key. Unknown
keys are refused too, so a typo cannot pass silently.

Sigma factors. The authors' generator draws hair shapes as
``mu + 0.75 sigma N(0,1)`` and loop peak radii as ``mu + 0.5 sigma N(0,1)``.
:class:`~core.model.YarnParams` states the spread of what is actually drawn,
so on read the file's sigmas are multiplied by 0.75 (hairs) and 0.5 (loops),
and on write they are divided by the same factors.

``use_migration: 0`` means the authors' generator keeps the fiber radius
fixed (``R_min = R_max = 1`` in effect) and ``use_flyaways: 0`` means no
flyaways; the stored values are kept verbatim in :class:`AuthorsFile` so the
file round-trips losslessly, and :meth:`AuthorsFile.effective_params` gives
the model the generator actually realises.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError

from core.errors import FormatError
from core.model import Normal, Sample, YarnParams

__all__ = ["AuthorsFile", "read_authors_params", "write_authors_params", "parse_authors_params",
           "format_authors_params", "HAIR_SIGMA_FACTOR", "LOOP_SIGMA_FACTOR"]

HAIR_SIGMA_FACTOR = 0.75
LOOP_SIGMA_FACTOR = 0.5

_SCALARS = {
    "ply_num": int, "fiber_num": int, "z_step_size": float, "z_step_num": int,
    "yarn_clock_wise": int, "fiber_clock_wise": int, "yarn_alpha": float, "alpha": float,
    "yarn_radius": float, "ellipse_long": float, "ellipse_short": float,
    "epsilon": float, "beta": float, "R_max": float, "use_migration": int, "s_i": float,
    "rho_min": float, "rho_max": float, "use_flyaways": int,
    "flyaway_hair_density": float, "flyaway_loop_density": float,
}
_VECTORS = ("aabb_min", "aabb_max")
_NORMALS = {  # file key -> (model field, sigma factor)
    "flyaway_hair_ze": ("hair_span_z", HAIR_SIGMA_FACTOR),
    "flyaway_hair_r0": ("hair_min_radius", HAIR_SIGMA_FACTOR),
    "flyaway_hair_re": ("hair_span_radius", HAIR_SIGMA_FACTOR),
    "flyaway_hair_pe": ("hair_span_theta", HAIR_SIGMA_FACTOR),
    "flyaway_loop_r1": ("loop_max_radius", LOOP_SIGMA_FACTOR),
}
_LEGACY = ("fly_step_size", "mu", "sigma", "flyaway_num")  # read by no one; kept verbatim
_ORDER = (
    "ply_num", "fiber_num", "", "aabb_min", "aabb_max", "", "z_step_size", "z_step_num",
    "fly_step_size", "", "yarn_clock_wise", "fiber_clock_wise", "yarn_alpha", "alpha", "",
    "yarn_radius", "ellipse_long", "ellipse_short", "", "epsilon", "beta", "R_max", "",
    "use_migration", "s_i", "rho_min", "rho_max", "", "use_flyaways", "flyaway_hair_density",
    "flyaway_hair_ze", "flyaway_hair_r0", "flyaway_hair_re", "flyaway_hair_pe",
    "flyaway_loop_density", "flyaway_loop_r1",
)
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class AuthorsFile:
    """Everything an authors' parameter file holds.

    ``params`` is the model as the file states it (flags aside); ``sample`` the
    straight sample the file describes (z extent of the bounding box, vertex
    spacing); ``aabb_min``/``aabb_max``, ``z_step_num`` and the two flags are
    kept so that writing what was read gives back the same file.
    """

    params: YarnParams
    aabb_min: tuple[float, float, float]
    aabb_max: tuple[float, float, float]
    z_step_size: float
    z_step_num: int
    use_migration: bool = True
    use_flyaways: bool = True
    legacy: dict[str, str] = field(default_factory=dict)

    @property
    def sample(self) -> Sample:
        return Sample(length=self.aabb_max[2] - self.aabb_min[2], spacing=self.z_step_size)

    def effective_params(self) -> YarnParams:
        """The model the authors' generator realises from this file (flags applied).

        Returns
        -------
        YarnParams
            The parameters.
        """
        p = self.params
        if not self.use_migration:
            p = p.replace(migration_min=1.0, migration_max=1.0)
        if not self.use_flyaways:
            p = p.replace(loop_density=0.0, hair_density=0.0)
        return p

    @classmethod
    def for_params(cls, params: YarnParams, sample: Sample | None = None) -> AuthorsFile:
        """The file the authors' generator needs for ``params`` on ``sample``.

        Parameters
        ----------
        params : YarnParams
            The parameters.
        sample : Sample, optional
            The sample to generate.

        Returns
        -------
        AuthorsFile
            The file.
        """
        sample = sample or Sample(length=1.0)
        half = 0.5 * sample.length
        reach = 0.5 * params.ply_radius + max(params.ellipse_x, params.ellipse_y)
        return cls(params=params, aabb_min=(-reach, -reach, -half), aabb_max=(reach, reach, half),
                   z_step_size=sample.spacing, z_step_num=sample.steps)


def _parse_number(key: str, token: str, kind: type) -> float | int:
    if not re.fullmatch(_NUMBER, token):
        raise FormatError(f"authors' parameter file: key '{key}' has a non-numeric value {token!r}")
    value = float(token)
    if not math.isfinite(value):
        raise FormatError(f"authors' parameter file: key '{key}' is not finite")
    if kind is int:
        if value != int(value):
            raise FormatError(f"authors' parameter file: key '{key}' must be an integer, got {token}")
        return int(value)
    return value


def parse_authors_params(text: str) -> AuthorsFile:
    """Parse the text of an authors' parameter file (strict; see module docstring).

    Parameters
    ----------
    text : str
        The file's text.

    Returns
    -------
    AuthorsFile
        The parsed file.

    Raises
    ------
    FormatError
        A missing, unknown or malformed key.
    """
    raw: dict[str, str] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition(":")
        key = key.strip()
        if not sep or not key:
            raise FormatError(f"authors' parameter file: line {lineno} is not 'key: value': {line!r}")
        if key in raw:
            raise FormatError(f"authors' parameter file: key '{key}' appears twice")
        known = key in _SCALARS or key in _VECTORS or key in _NORMALS or key in _LEGACY
        if not known:
            raise FormatError(f"authors' parameter file: unknown key '{key}' on line {lineno}")
        raw[key] = value.strip()

    def need(key: str) -> str:
        if key not in raw:
            raise FormatError(f"authors' parameter file: missing key '{key}'")
        return raw[key]

    s = {k: _parse_number(k, need(k), kind) for k, kind in _SCALARS.items()}
    vec = {}
    for key in _VECTORS:
        tokens = [t for t in re.split(r"[\s,]+", need(key).strip("[] ")) if t]
        if len(tokens) != 3:
            raise FormatError(f"authors' parameter file: key '{key}' needs 3 numbers, e.g. [x,y,z]")
        vec[key] = tuple(_parse_number(key, t, float) for t in tokens)
    normals = {}
    for key, (name, factor) in _NORMALS.items():
        tokens = need(key).split()
        if len(tokens) != 2:
            raise FormatError(f"authors' parameter file: key '{key}' needs 'mean std', got {raw[key]!r}")
        mean, std = (_parse_number(key, t, float) for t in tokens)
        normals[name] = Normal(mean=mean, std=std * factor)
    for flag in ("yarn_clock_wise", "fiber_clock_wise", "use_migration", "use_flyaways"):
        if s[flag] not in (0, 1):
            raise FormatError(f"authors' parameter file: key '{flag}' must be 0 or 1")
    try:
        params = YarnParams(
            plies=s["ply_num"], fibers_per_ply=s["fiber_num"], ply_radius=s["yarn_radius"],
            ply_pitch=-s["yarn_alpha"] if s["yarn_clock_wise"] else s["yarn_alpha"],
            ellipse_x=s["ellipse_long"], ellipse_y=s["ellipse_short"],
            density_epsilon=s["epsilon"], density_beta=s["beta"],
            fiber_pitch=-s["alpha"] if s["fiber_clock_wise"] else s["alpha"],
            migration_min=s["rho_min"], migration_max=s["rho_max"],
            migration_frequency=s["s_i"],
            loop_density=s["flyaway_loop_density"], hair_density=s["flyaway_hair_density"],
            **normals,
        )
    except ValidationError as exc:
        raise FormatError("authors' parameter file: " + _first_error(exc)) from None
    if s["R_max"] != 1:
        raise FormatError("authors' parameter file: key 'R_max' must be 1 (the density of Eq. 1 "
                          "is defined on the unit disc)")
    if s["z_step_size"] <= 0 or s["z_step_num"] < 1:
        raise FormatError("authors' parameter file: 'z_step_size' and 'z_step_num' must be positive")
    if vec["aabb_max"][2] <= vec["aabb_min"][2]:
        raise FormatError("authors' parameter file: 'aabb_max' z must exceed 'aabb_min' z")
    return AuthorsFile(
        params=params, aabb_min=vec["aabb_min"], aabb_max=vec["aabb_max"],
        z_step_size=s["z_step_size"], z_step_num=s["z_step_num"],
        use_migration=bool(s["use_migration"]), use_flyaways=bool(s["use_flyaways"]),
        legacy={k: raw[k] for k in _LEGACY if k in raw},
    )


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "parameters"
    return f"{where}: {err['msg']}"


def _g(x: float) -> str:
    return f"{x:.9g}"


def format_authors_params(f: AuthorsFile) -> str:
    """The text of an authors' parameter file; inverse of :func:`parse_authors_params`.

    Parameters
    ----------
    f : AuthorsFile
        The file.

    Returns
    -------
    str
        Its text.
    """
    p = f.params
    values = {
        "ply_num": str(p.plies), "fiber_num": str(p.fibers_per_ply),
        "aabb_min": "[" + ",".join(_g(v) for v in f.aabb_min) + "]",
        "aabb_max": "[" + ",".join(_g(v) for v in f.aabb_max) + "]",
        "z_step_size": _g(f.z_step_size), "z_step_num": str(f.z_step_num),
        "yarn_clock_wise": "1" if p.ply_pitch < 0 else "0",
        "fiber_clock_wise": "1" if p.fiber_pitch < 0 else "0",
        "yarn_alpha": _g(abs(p.ply_pitch)), "alpha": _g(abs(p.fiber_pitch)),
        "yarn_radius": _g(p.ply_radius), "ellipse_long": _g(p.ellipse_x),
        "ellipse_short": _g(p.ellipse_y), "epsilon": _g(p.density_epsilon),
        "beta": _g(p.density_beta), "R_max": "1",
        "use_migration": "1" if f.use_migration else "0", "s_i": _g(p.migration_frequency),
        "rho_min": _g(p.migration_min), "rho_max": _g(p.migration_max),
        "use_flyaways": "1" if f.use_flyaways else "0",
        "flyaway_hair_density": _g(p.hair_density), "flyaway_loop_density": _g(p.loop_density),
    }
    for key, (name, factor) in _NORMALS.items():
        n: Normal = getattr(p, name)
        values[key] = f"{_g(n.mean)} {_g(n.std / factor)}"
    values.update(f.legacy)
    values.setdefault("fly_step_size", "0")
    lines = []
    for key in _ORDER:
        if not key:
            lines.append("")
        elif key in values:
            lines.append(f"{key}: {values[key]}")
    lines += [f"{k}: {v}" for k, v in f.legacy.items() if k not in _ORDER]
    return "\n".join(lines) + "\n"


def read_authors_params(path: str | Path) -> AuthorsFile:
    """Read an authors' parameter file.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    AuthorsFile
        The parsed file.
    """
    try:
        text = Path(path).read_text()
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a text file") from None
    return parse_authors_params(text)


def write_authors_params(path: str | Path, f: AuthorsFile | YarnParams) -> None:
    """Write an authors' parameter file.

    Parameters
    ----------
    path : str or Path
        Where to write.
    f : AuthorsFile or YarnParams
        The file, or parameters to write as one (:meth:`AuthorsFile.for_params`).
    """
    if isinstance(f, YarnParams):
        f = AuthorsFile.for_params(f)
    Path(path).write_text(format_authors_params(f))
