"""Sweep files: the schema and the expansion into points.

The file format is described in :mod:`capsort.study.sweep` and ``docs/sweeps.md``;
:func:`load_sweep` validates a file (one-line errors naming the file and key)
and expands it into :class:`Point` objects, one per run, that
:func:`capsort.study.sweep.run.run_sweep` executes.
"""

from __future__ import annotations

import copy
import itertools
import json
import re
import typing
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from capsort.io.case import Case, load_case
from capsort.io.case_input import CaseError, format_validation_error, read_yaml_file, yaml_load
from capsort.io.placement import mesh_request


# ------------------------------------------------------------------------ schema
class SweepSpec(BaseModel):
    """The content of a sweep file (see :mod:`capsort.study.sweep` and ``docs/sweeps.md``)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    base: str | dict[str, Any]
    description: str | None = None
    set_: dict[str, Any] = Field(default_factory=dict, alias="set")
    vary: dict[str, list[Any]] = Field(default_factory=dict)
    zip_: dict[str, list[Any]] | list[dict[str, list[Any]]] | None = Field(None, alias="zip")
    name: str | None = None

    @property
    def zip_groups(self) -> list[dict[str, list[Any]]]:
        """The ``zip`` lists as a list of groups (a single mapping is one group)."""
        if self.zip_ is None:
            return []
        return [self.zip_] if isinstance(self.zip_, dict) else list(self.zip_)

    @model_validator(mode="after")
    def _check(self) -> SweepSpec:
        seen: dict[str, str] = {}
        for section, keys in [("set", list(self.set_))] + [("vary", list(self.vary))] + [
                ("zip", list(g)) for g in self.zip_groups]:
            for key in keys:
                where = check_case_key(key)
                if where:
                    raise ValueError(f"{section}.{key}: {where}")
                if key in seen:
                    raise ValueError(f"{section}.{key}: also given in {seen[key]}")
                seen[key] = section
        for key, values in self.vary.items():
            if not values:
                raise ValueError(f"vary.{key}: empty list")
        for group in self.zip_groups:
            if not group:
                raise ValueError("zip: empty group")
            lengths = {k: len(v) for k, v in group.items()}
            if min(lengths.values()) == 0:
                raise ValueError(f"zip.{min(lengths, key=lengths.get)}: empty list")
            if len(set(lengths.values())) > 1:
                desc = ", ".join(f"{k} has {n}" for k, n in lengths.items())
                raise ValueError(f"zip.{next(iter(group))}: lists must have equal lengths ({desc})")
        return self


def check_case_key(key: str) -> str | None:
    """Why a dotted key is not a case key (``None`` if it is one).

    Walks the :class:`~capsort.case.Case` schema, so a typo in a sweep file is
    reported once, before anything runs, rather than failing every point.
    """
    model: Any = Case
    parts = key.split(".")
    if not all(parts):
        return "not a dotted key path"
    for i, part in enumerate(parts):
        if model is None:
            return f"{'.'.join(parts[:i])} is a value, not a section"
        fields = model.model_fields
        if part not in fields:
            return "not a case key" if i else "unknown section (scene, capsule, numerics, output)"
        model = _section_model(fields[part].annotation)
    return None


def _section_model(ann):
    """The section model of a field's annotation (``Train | None`` → ``Train``), or None."""
    for candidate in (ann, *typing.get_args(ann)):
        if isinstance(candidate, type) and issubclass(candidate, BaseModel):
            return candidate
    return None


# ------------------------------------------------------------------------ points
@dataclass
class Point:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep's Cartesian order (the table's row order).
    name : str
        Run-directory name under ``OUT/points/``.
    values : dict
        Varied key path -> value for this point.
    case_data : dict or None
        The validated case as a JSON-able mapping (``None`` if it is invalid).
    error : str or None
        Why the point's case is invalid (the point is recorded as failed).
    """

    index: int
    name: str
    values: dict[str, Any]
    case_data: dict | None = None
    error: str | None = None

    @cached_property
    def geometry(self) -> str:
        """Points with the same key share a mesh and an FE operator (see :func:`geometry_key`)."""
        return geometry_key(self.case_data) if self.case_data is not None else ""


def geometry_key(case_data: dict) -> str:
    """A string equal for two cases exactly when they share mesh, operator and caches.

    Bounded scenes are keyed by the mesh builder's parameters (the on-disk mesh
    cache key's content, :func:`capsort.scenes.mesh_request`) and the FE solver;
    every scene adds the spherical-harmonic degree, which keys capsort's
    in-process caches of grids and quadrature rules.
    """
    case = Case.model_validate(case_data)
    scene = case.scene
    if scene.kind in ("device", "duct"):
        mesh: Any = mesh_request(scene)
    elif scene.kind == "mesh":
        mesh = ("file", scene.file)
    else:
        mesh = (scene.kind,)
    return json.dumps([mesh, case.numerics.solver, case.numerics.degree], sort_keys=True,
                      default=str)


def set_path(data: dict, key: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``key = "a.b.c"``, creating sections (in place)."""
    *sections, leaf = key.split(".")
    node = data
    for part in sections:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise CaseError(f"{key}: {part} is not a section in the base case")
        node = nxt
    node[leaf] = copy.deepcopy(value)


def _format_value(value: Any) -> str:
    """Compact text of a varied value for a run name (``0.05``, ``true``, ``0,1,0``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list | tuple):
        return ",".join(_format_value(v) for v in value)
    return str(value)


def _labels(keys: list[str]) -> dict[str, str]:
    """Short label of each key: its last component, or the full path where those clash."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


_PLACEHOLDER = re.compile(r"\{([^{}:]+)(?::([^{}]*))?\}")
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+,-]+")


def render_name(template: str | None, values: dict[str, Any], index: int) -> str:
    """The run-directory name of a point.

    Parameters
    ----------
    template : str or None
        ``{key}`` placeholders, where ``key`` is a varied key's full path
        (``{capsule.Ca}``), its last component (``{Ca}``) or ``index``; an
        optional format spec follows a colon (``{Ca:.3f}``).  ``None``: the
        varied values joined as ``Ca=0.05_h_ini=0.15`` (``point`` if nothing
        varies).
    values : dict
        Varied key path -> value.
    index : int

    Returns
    -------
    str
        The name with characters other than letters, digits and ``._=+,-``
        replaced by ``_`` (it is a directory name).

    Raises
    ------
    KeyError
        For a placeholder that names no varied key.
    """
    labels = _labels(list(values))
    if template is None:
        name = "_".join(f"{labels[k]}={_format_value(v)}" for k, v in values.items()) or "point"
    else:
        lookup: dict[str, Any] = {"index": index}
        lookup.update({labels[k]: v for k, v in values.items()})
        lookup.update({k.rsplit(".", 1)[-1]: v for k, v in values.items()})
        lookup.update(values)

        def sub(m: re.Match) -> str:
            key, spec = m.group(1), m.group(2)
            if key not in lookup:
                raise KeyError(key)
            v = lookup[key]
            return format(v, spec) if spec else _format_value(v)

        name = _PLACEHOLDER.sub(sub, template)
    return _UNSAFE.sub("_", name).strip("._") or f"point{index}"


def _axes(spec: SweepSpec) -> list[list[dict[str, Any]]]:
    """Each axis of the product as a list of {key: value} assignments."""
    axes = [[{k: v} for v in values] for k, values in spec.vary.items()]
    for group in spec.zip_groups:
        n = len(next(iter(group.values())))
        axes.append([{k: vals[i] for k, vals in group.items()} for i in range(n)])
    return axes


@dataclass
class Sweep:
    """A loaded sweep file: where it came from, its spec, base case and points."""

    path: Path | None
    spec: SweepSpec
    base: dict
    points: list[Point] = field(default_factory=list)

    @property
    def varied_keys(self) -> list[str]:
        keys = list(self.spec.vary)
        for group in self.spec.zip_groups:
            keys.extend(group)
        return keys


def _pydantic_message(err: ValidationError, source: str) -> str:
    return format_validation_error(err, source, known="base, description, set, vary, zip, name")


def _read_base(base: str | dict, sweep_dir: Path, source: str) -> dict:
    """The base case as a dict, validated (errors name the base file or the sweep's key)."""
    if isinstance(base, dict):
        try:
            load_case(base)
        except CaseError as exc:
            raise CaseError(f"{source}: base: {str(exc).removeprefix('case: ')}") from None
        return copy.deepcopy(base)
    path = Path(base)
    if not path.is_absolute():
        path = sweep_dir / path
    if not path.exists():
        raise CaseError(f"{source}: base: case file {base} not found (looked for {path})")
    load_case(path)  # raises a CaseError naming the base file and its key
    data = yaml_load(path.read_text()) or {}
    _resolve_mesh_file(data, path.parent)
    return data


def load_sweep(source: str | Path | dict, base_dir: str | Path | None = None) -> Sweep:
    """Read and validate a sweep file and expand its points.

    Parameters
    ----------
    source : path or dict
        A sweep YAML file, or its content as a mapping.
    base_dir : path, optional
        Directory a relative ``base`` is resolved against when ``source`` is a
        mapping (default: the current directory).

    Returns
    -------
    Sweep
        With one :class:`Point` per combination, in Cartesian order (the last
        axis varies fastest).  A point whose values the case schema rejects is
        kept with its ``error`` set: it is recorded as failed, not fatal.

    Raises
    ------
    CaseError
        One line naming the sweep file (or base case file) and the key.
    """
    if isinstance(source, dict):
        path, text_source, data = None, "sweep", source
        sweep_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(source)
        text_source, sweep_dir = str(path), path.parent
        data = read_yaml_file(path, "sweep file")
        if not isinstance(data, dict):
            raise CaseError(f"{path}: a sweep file must be a mapping (base, vary, ...)")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise CaseError(_pydantic_message(err, text_source)) from None
    base = _read_base(spec.base, sweep_dir, text_source)
    for key, value in spec.set_.items():
        try:
            set_path(base, key, value)
        except CaseError as exc:
            raise CaseError(f"{text_source}: set.{exc}") from None
    sweep = Sweep(path=path, spec=spec, base=base)
    sweep.points = _expand(sweep, text_source, sweep_dir)
    return sweep


def _resolve_mesh_file(data: dict, directory: Path) -> None:
    """Make a relative ``scene.file`` absolute against ``directory`` (as load_case does)."""
    scene = data.get("scene")
    if isinstance(scene, dict) and isinstance(scene.get("file"), str):
        if not Path(scene["file"]).is_absolute():
            scene["file"] = str((directory / scene["file"]).resolve())


def _expand(sweep: Sweep, source: str, sweep_dir: Path) -> list[Point]:
    points: list[Point] = []
    names: dict[str, int] = {}
    for index, combo in enumerate(itertools.product(*_axes(sweep.spec))):
        values: dict[str, Any] = {}
        for part in combo:
            values.update(part)
        try:
            name = render_name(sweep.spec.name, values, index)
        except KeyError as exc:
            raise CaseError(f"{source}: name: {{{exc.args[0]}}} is not a varied key "
                            f"(varied: {', '.join(values) or 'none'})") from None
        except (ValueError, TypeError) as exc:
            raise CaseError(f"{source}: name: {exc}") from None
        if name in names:
            raise CaseError(f"{source}: name: points {names[name]} and {index} both get the "
                            f"name {name!r}; give a template that tells them apart")
        names[name] = index
        point = Point(index=index, name=name, values=values)
        data = copy.deepcopy(sweep.base)
        try:
            for key, value in values.items():
                set_path(data, key, value)
            _resolve_mesh_file(data, sweep_dir)
            point.case_data = load_case(data).model_dump(mode="json")
        except CaseError as exc:
            point.error = str(exc).removeprefix("case: ")
        points.append(point)
    return points
