"""Reading the programs' YAML configs into validated dataclasses, and saving them and the result
tables (CSV) with results."""

from __future__ import annotations

import copy
import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from auv_envs.control import CoordinationGains, PathFollowingGains
from auv_envs.core.config import SimConfig
from auv_envs.yaml_io import safe_load

CONFIG_DIR = Path(__file__).resolve().parent / "configs"


def load_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML mapping from ``path``; a clear error if the file is missing or not a mapping."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file not found: {p}")
    with p.open() as f:
        data = safe_load(f.read())
    if not isinstance(data, Mapping):
        raise ValueError(f"config file {p} must hold a YAML mapping at the top level")
    return dict(data)


def check_keys(section: str, data: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"unknown keys {unknown} in '{section}'; accepted: {sorted(allowed)}")


def check_min_int(name: str, value: Any, minimum: int) -> int:
    """An integer (not a bool) ``>= minimum``, else ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return value


def check_scenario_entry(
    where: str, entry: Any, allowed: set[str], names: set[str]
) -> tuple[dict[str, Any], str]:
    """One entry of a config's ``scenarios`` list: a mapping with only ``allowed`` keys and a
    ``name`` that is a word not in ``names`` (added to it). Returns ``(entry, name)``."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a mapping, got {type(entry).__name__}")
    check_keys(where, entry, allowed)
    name = entry.get("name")
    if not isinstance(name, str) or not name or not name.replace("_", "").isalnum():
        raise ValueError(f"{where}.name must be a word (letters, digits, _), got {name!r}")
    if name in names:
        raise ValueError(f"{where}: duplicate scenario name {name!r}")
    names.add(name)
    return dict(entry), name


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b.c=VALUE"`` -> ``(["a", "b", "c"], VALUE)``, VALUE read as YAML (``512``, ``3e-4``,
    ``true``, ``null``, ``[64, 64]``, ``{pi: [8]}``; anything else stays a string)."""
    key, sep, value = str(text).partition("=")
    parts = key.strip().split(".")
    if not sep or not all(p.strip() for p in parts):
        raise ValueError(
            f"--set expects KEY=VALUE with a dotted KEY (e.g. algo.hyperparameters.lr=3e-4), "
            f"got {text!r}"
        )
    try:
        parsed = safe_load(value) if value.strip() else ""
    except yaml.YAMLError as e:
        raise ValueError(f"--set {text}: unreadable value: {' '.join(str(e).split())}") from None
    return [p.strip() for p in parts], parsed


def check_override_path(
    text: str,
    parts: list[str],
    top_keys: set[str],
    section_keys: Mapping[str, set[str]],
    open_sections: set[str],
) -> None:
    """The fixed levels of the dotted key ``parts`` of ``--set text`` exist: the top level is one
    of ``top_keys``, a section's key one of ``section_keys[section]``, and only the
    ``open_sections`` (``"section.key"``) go deeper. ``ValueError`` names the accepted keys."""
    top = parts[0]
    if top not in top_keys:
        raise ValueError(f"--set {text}: unknown key {top!r}; accepted: {sorted(top_keys)}")
    if len(parts) == 1:
        return
    if top not in section_keys:
        raise ValueError(f"--set {text}: {top!r} is a value, not a section")
    sub = parts[1]
    if sub not in section_keys[top]:
        accepted = sorted(section_keys[top])
        raise ValueError(f"--set {text}: unknown key {sub!r} in {top!r}; accepted: {accepted}")
    if len(parts) > 2 and f"{top}.{sub}" not in open_sections:
        raise ValueError(f"--set {text}: '{top}.{sub}' is a value, not a section")


def apply_overrides(
    raw: Mapping[str, Any],
    overrides: list[str],
    top_keys: set[str],
    section_keys: Mapping[str, set[str]],
    open_sections: set[str],
) -> dict[str, Any]:
    """A copy of the raw config ``raw`` with every ``"dotted.key=VALUE"`` of ``overrides``
    (``--set``, repeatable) set in order, intermediate sections created as needed. The fixed
    levels are checked here (:func:`check_override_path`); deeper keys are left to the program's
    config validation, whose errors name the section, the unknown key and the accepted ones."""
    cfg = copy.deepcopy(dict(raw))
    for text in overrides:
        parts, value = parse_override(text)
        check_override_path(text, parts, top_keys, section_keys, open_sections)
        node = cfg
        for k, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, Mapping):
                where = ".".join(parts[: k + 1])
                raise ValueError(
                    f"--set {text}: {where!r} holds {child!r}, not a mapping; set it whole "
                    f"(e.g. --set {where}={{key: value}})"
                )
            else:
                child = node[part] = dict(child)
            node = child
        node[parts[-1]] = value
    return cfg


def gains_from_dict(data: Mapping[str, Any] | None) -> tuple[PathFollowingGains, CoordinationGains]:
    data = dict(data or {})
    check_keys("gains", data, {"path_following", "coordination"})
    try:
        pf = PathFollowingGains(**dict(data.get("path_following") or {}))
        co = CoordinationGains(**dict(data.get("coordination") or {}))
    except TypeError as e:  # unknown gain name
        raise ValueError(f"gains: {e}") from None
    return pf, co


def sim_from_dict(data: Mapping[str, Any] | None) -> SimConfig:
    return SimConfig.from_dict(dict(data or {}))


def save_yaml(data: Mapping[str, Any], path: str | Path) -> None:
    Path(path).write_text(yaml.safe_dump(_plain(data), sort_keys=False))


def _plain(v: Any) -> Any:
    """YAML-safe plain data (tuples to lists, numpy scalars to floats)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "tolist"):
        return _plain(v.tolist())
    return v


def write_rows_csv(
    rows: list[Mapping[str, Any]], fields: tuple[str, ...], path: str | Path
) -> None:
    """Result rows as CSV: the ``fields`` columns in order, strings as they are, numbers with 6
    significant digits (``nan`` / ``inf`` as Python prints them)."""
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(fields)
        for r in rows:
            w.writerow([r[k] if isinstance(r[k], str) else f"{r[k]:.6g}" for k in fields])
