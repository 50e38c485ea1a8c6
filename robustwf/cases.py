"""Case files: a farm, its turbine, the wake model and the ambient conditions in one YAML.

A case is loaded from a shipped name (``"acc2019"`` -> ``data/cases/acc2019.yaml``) or a path.
Unknown top-level keys are errors; sections other than ``farm``, ``turbine``, ``model`` and
``inflow`` (``controller``, ``simulation`` ...) are kept as plain mappings for the stages that
read them.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

from robustwf.datafiles import data_path
from robustwf.errors import ConfigError, read_yaml
from robustwf.farm import Farm
from robustwf.solver import Inflow
from robustwf.turbine import Turbine, load_windio_turbine, nrel5mw
from robustwf.turbine_library import library_turbine, load_turbine, turbine_names
from robustwf.wake.models import WakeModel, get_model
from robustwf.wake.params import WakeParams

__all__ = ["Case", "load_case", "build_model", "load_params_file", "with_params_file"]

_TOP_KEYS = {
    "base",
    "name",
    "farm",
    "turbine",
    "model",
    "inflow",
    "controller",
    "simulation",
    "plant",
    "estimator",
    "optimizer",
}


@dataclass(frozen=True)
class Case:
    """A loaded case.

    Parameters
    ----------
    name
        Case name.
    farm
        Layout and turbine type.
    model
        The surrogate wake model with its parameters.
    inflow
        The nominal (true) ambient conditions.
    sections
        The remaining sections as mappings (``controller``, ``simulation``, ...).
    """

    name: str
    farm: Farm
    model: WakeModel
    inflow: Inflow
    sections: dict[str, Any] = field(default_factory=dict)

    @property
    def n_turbines(self) -> int:
        """Number of turbines T."""
        return self.farm.n_turbines

    @property
    def wind_direction(self) -> float:
        """Nominal wind direction [deg, meteorological]."""
        return float(self.inflow.wind_direction)


def _turbine(spec: Any, where: Path | None) -> Turbine:
    """The case's turbine: ``None`` (the NREL 5 MW), a library name or windIO file path, or a
    mapping ``{type: <library name> | windio, file, rotor_diameter, hub_height}``."""
    if spec is None:
        return nrel5mw()
    if isinstance(spec, str):
        return load_turbine(spec, where)
    if not isinstance(spec, dict):
        raise ConfigError("turbine", "a library name, a windIO file path or a mapping", spec)
    spec = dict(spec)
    kind = spec.pop("type", "nrel5mw")
    if kind == "nrel5mw":
        unknown = set(spec) - {"rotor_diameter", "hub_height"}
        if unknown:
            raise ConfigError(
                "turbine", "keys among ['type', 'rotor_diameter', 'hub_height']", sorted(unknown)
            )
        return nrel5mw(**spec)
    if kind == "windio":
        if "file" not in spec:
            raise ConfigError("turbine.file", "a windIO turbine YAML path (missing)", sorted(spec))
        path = Path(spec["file"])
        if where is not None and not path.is_absolute():
            path = where.parent / path
        return load_windio_turbine(path)
    if not isinstance(kind, str) or kind.lower() not in [n.lower() for n in turbine_names()]:
        raise ConfigError("turbine.type", f"'nrel5mw', 'windio' or one of {turbine_names()}",
                          kind)
    unknown = set(spec) - {"rotor_diameter", "hub_height"}
    if unknown:
        raise ConfigError(
            "turbine", "keys among ['type', 'rotor_diameter', 'hub_height']", sorted(unknown)
        )
    turbine = library_turbine(kind)
    return turbine.replace(**{k: float(v) for k, v in spec.items()}) if spec else turbine


def load_params_file(path: str | Path, model: str) -> Any:
    """The parameters of a parameter file written by ``robustwf calibrate`` (any formulation).

    The file is a YAML mapping with ``model`` (the formulation's name) and ``params`` (every
    parameter of the formulation's parameter class, e.g. ``tip_speed_ratio`` for
    ``floris-gch``); a ``calibration`` report beside them is ignored.

    Parameters
    ----------
    path
        The YAML file.
    model
        The formulation the parameters must belong to (``"bastankhah2016"``).

    Raises
    ------
    ConfigError
        The file is missing or not such a mapping (field: the path), it names another
        formulation (field ``<path>: model``) or a parameter is unknown, missing or invalid.
    """
    from robustwf.wake.registry import get_formulation

    path = Path(path)
    if not path.is_file():
        raise ConfigError("params.file", "an existing parameter YAML (written by robustwf "
                          "calibrate)", str(path))
    data = read_yaml(path, "params.file")
    if not isinstance(data, dict) or not isinstance(data.get("params"), dict):
        raise ConfigError(str(path), "a mapping with 'model' and a 'params' mapping (as written "
                          "by robustwf calibrate)", type(data).__name__)
    if data.get("model", model) != model:
        raise ConfigError(f"{path}: model", f"parameters of {model!r}", data.get("model"))
    params_type = get_formulation(model).params_type
    values = data["params"]
    known = {f.name for f in fields(params_type)}
    unknown = set(values) - known
    if unknown:
        raise ConfigError(f"{path}: params", f"keys among {sorted(known)} for {model!r}",
                          sorted(unknown))
    missing = {f.name for f in fields(params_type)
               if f.default is MISSING and f.default_factory is MISSING} - set(values)
    if missing:
        raise ConfigError(f"{path}: params", f"values for {sorted(missing)}", "missing")
    return params_type(**values)


def build_model(spec: Any, where: Path | None = None) -> WakeModel:
    """A wake model from a case's ``model`` section.

    Parameters
    ----------
    spec
        ``None`` (the default model), a model name, or a mapping ``{name, params}`` where
        ``params`` is a parameter-set name, a mapping of overrides with an optional ``base``
        set name, a parameter object, or ``{file: path}``: a parameter file written by
        ``robustwf calibrate`` (:func:`load_params_file`; it must belong to ``name``).
    where
        The case file; a relative ``params.file`` is resolved against its folder (against
        the working directory without one).
    """
    if spec is None:
        return get_model()
    if isinstance(spec, str):
        return get_model(spec)
    if not isinstance(spec, dict):
        raise ConfigError("model", "a model name or a mapping", spec)
    unknown = set(spec) - {"name", "params"}
    if unknown:
        raise ConfigError("model", "keys among ['name', 'params']", sorted(unknown))
    name = spec.get("name", "bastankhah2016")
    params = spec.get("params")
    if isinstance(params, dict) and "file" in params:
        if set(params) != {"file"}:
            raise ConfigError("model.params", "{file: path} alone (no overrides beside it)",
                              sorted(params))
        path = Path(str(params["file"]))
        if where is not None and not path.is_absolute():
            path = where.parent / path
        try:
            params = load_params_file(path, name)
        except ConfigError as err:
            raise ConfigError("model.params.file", f"a parameter file of {name!r} "
                              f"({err.field}: {err.expected})", err.received) from err
    elif isinstance(params, dict):
        params = dict(params)
        base = params.pop("base", None)
        default = get_model(name).params if base is None else get_model(name, base).params
        params = default.with_overrides(params)
    elif params is not None and not isinstance(params, (str, WakeParams)):
        raise ConfigError("model.params", "a set name, a mapping or {file: path}", params)
    return get_model(name, params)


#: sections a derived case replaces whole; the others it merges key by key over its base's
_WHOLE_SECTIONS = ("name", "farm", "turbine", "model")


def _case_mapping(source: str | Path | dict, where: Path | None, seen: tuple[str, ...]
                  ) -> tuple[dict, Path | None, Path | None]:
    """The case's mapping with its ``base`` resolved, its file, and the file its ``model``
    section comes from (relative parameter files resolve against it)."""
    path: Path | None = None
    if isinstance(source, dict):
        data = dict(source)
    else:
        path = Path(source)
        if where is not None and not path.is_absolute() and (where.parent / path).exists():
            path = where.parent / path
        if not path.exists():
            shipped = data_path(f"cases/{source}.yaml")
            if not shipped.exists():
                raise ConfigError(
                    "case", "a shipped case name ('acc2019') or an existing YAML file", str(source)
                )
            path = shipped
        data = read_yaml(path, "case")
    if not isinstance(data, dict):
        raise ConfigError("case", "a mapping", type(data).__name__)
    base = data.pop("base", None)
    if base is None:
        return data, path, path
    key = str(base)
    if key in seen:
        raise ConfigError("case.base", "a chain of bases without a cycle", " -> ".join(
            (*seen, key)))
    merged, base_path, model_where = _case_mapping(base, path, (*seen, key))
    for section, value in data.items():
        old = merged.get(section)
        if section not in _WHOLE_SECTIONS and isinstance(old, dict) and isinstance(value, dict):
            merged[section] = {**old, **value}
        else:
            merged[section] = value
    if "model" in data:
        model_where = path
    return merged, path, model_where


def load_case(source: str | Path | dict) -> Case:
    """Load a case by shipped name, YAML path or mapping.

    A case may name a ``base`` case (a shipped name or a path, relative to its own file): it
    is the base with this case's sections over it; ``name``, ``farm``, ``turbine`` and ``model``
    replace the base's whole, the other sections (``inflow``, ``controller``, ``plant``,
    ``estimator``, ...) key by key.

    Parameters
    ----------
    source
        A shipped case name (``"acc2019"``), the path of a case YAML file, or its content as a
        mapping.
    """
    data, path, model_where = _case_mapping(source, None, ())
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError("case", f"keys among {sorted(_TOP_KEYS)}", sorted(unknown))
    if "farm" not in data:
        raise ConfigError("case.farm", "a mapping with x and y (missing)", sorted(data))
    farm_spec = data["farm"]
    if (
        not isinstance(farm_spec, dict)
        or set(farm_spec) - {"x", "y"}
        or not {"x", "y"} <= set(farm_spec)
    ):
        raise ConfigError("case.farm", "a mapping with exactly x and y [m]", farm_spec)
    turbine = _turbine(data.get("turbine"), path)
    farm = Farm(farm_spec["x"], farm_spec["y"], turbine, name=str(data.get("name", "case")),
                allow_close=False)
    inflow_spec = data.get("inflow", {}) or {}
    if not isinstance(inflow_spec, dict):
        raise ConfigError("case.inflow", "a mapping", inflow_spec)
    allowed = {
        "wind_speed",
        "wind_direction",
        "turbulence_intensity",
        "air_density",
        "shear_exponent",
        "reference_height",
    }
    unknown = set(inflow_spec) - allowed
    if unknown:
        raise ConfigError("case.inflow", f"keys among {sorted(allowed)}", sorted(unknown))
    inflow = Inflow(**inflow_spec)
    inflow.arrays()
    sections = {
        k: v for k, v in data.items() if k not in {"name", "farm", "turbine", "model", "inflow"}
    }
    return Case(
        name=str(data.get("name", "case")),
        farm=farm,
        model=build_model(data.get("model"), model_where),
        inflow=inflow,
        sections=sections,
    )


def with_params_file(case: Case, path: str | Path) -> Case:
    """The case with its wake model's parameters read from a parameter file (the form
    ``robustwf run --params FILE`` uses; the file must belong to the case's formulation).

    Parameters
    ----------
    case
        The loaded case.
    path
        A parameter YAML written by ``robustwf calibrate`` (:func:`load_params_file`).
    """
    from dataclasses import replace

    name = case.model.name
    return replace(case, model=get_model(name, load_params_file(path, name)))
