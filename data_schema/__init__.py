"""Versioned, machine-readable schemas of forcelabel's file formats.

Each format ``<name>`` has one JSON file per incompatible version, ``<name>/v<N>.json``; readers
keep accepting old versions (see ``README.md`` here).
"""

from __future__ import annotations

import json
import re
from importlib import resources
from typing import Any

__all__ = [
    "LABELS_H5_VERSION",
    "SEQ_NPZ_VERSION",
    "SchemaNotFoundError",
    "available_versions",
    "entry_errors",
    "load_schema",
]

#: The ``seq.npz`` schema version this code writes and reads by default.
SEQ_NPZ_VERSION = 1
#: The label store (``labels_h5``) schema version this code writes.
LABELS_H5_VERSION = 1

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_VERSION_RE = re.compile(r"^v([1-9][0-9]*)\.json$")


class SchemaNotFoundError(LookupError):
    """No schema of that name, or no such version of it."""


def _root():
    return resources.files(__name__)


def _names() -> list[str]:
    return sorted(
        p.name for p in _root().iterdir() if p.is_dir() and _NAME_RE.match(p.name)
    )


def available_versions(name: str) -> list[int]:
    """Versions of schema ``name`` shipped with this package, ascending (empty if unknown)."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        return []
    folder = _root() / name
    if not folder.is_dir():
        return []
    found = (_VERSION_RE.match(p.name) for p in folder.iterdir())
    return sorted(int(m.group(1)) for m in found if m)


def load_schema(name: str, version: int = 1) -> dict[str, Any]:
    """Read schema ``data_schema/<name>/v<version>.json``.

    Parameters
    ----------
    name : str
        Format name, e.g. ``"seq_npz"``.
    version : int
        Schema version (default 1).

    Returns
    -------
    dict
        The parsed JSON (a fresh copy on every call).

    Raises
    ------
    SchemaNotFoundError
        Unknown name or version; the message lists what exists.
    """
    if not isinstance(name, str) or not _NAME_RE.match(name) or name not in _names():
        raise SchemaNotFoundError(
            f"unknown schema {name!r}; available: {', '.join(_names()) or 'none'}"
        )
    if isinstance(version, bool) or not isinstance(version, int):
        raise SchemaNotFoundError(f"schema version must be an int, got {version!r}")
    versions = available_versions(name)
    if version not in versions:
        raise SchemaNotFoundError(
            f"schema {name!r} has no version {version}; available: "
            + ", ".join(f"v{v}" for v in versions)
        )
    text = (_root() / name / f"v{version}.json").read_text(encoding="utf-8")
    schema = json.loads(text)
    if schema.get("schema_version") != version or schema.get("name") != name:
        raise SchemaNotFoundError(
            f"data_schema/{name}/v{version}.json declares name={schema.get('name')!r}, "
            f"schema_version={schema.get('schema_version')!r}"
        )
    return schema


def entry_errors(entries: dict, dims: dict, dtype_kinds, noun: str) -> list[str]:
    """What is inconsistent between a schema's entries (keys or datasets, each with ``dtype``
    and ``shape``) and its dimensions (each optionally ``defined_by`` an entry): unknown dtype
    kinds, undeclared dimensions, dimensions defined by no ``noun``."""
    errors = []
    for key, spec in entries.items():
        if spec["dtype"] not in dtype_kinds:
            errors.append(f"{key}: unknown dtype kind {spec['dtype']!r}")
        errors += [
            f"{key}: undeclared dimension {d!r}"
            for d in spec["shape"]
            if not (isinstance(d, int) or d in dims)
        ]
    for name, dim in dims.items():
        if "defined_by" in dim and dim["defined_by"] not in entries:
            errors.append(f"dim {name}: defined_by {dim['defined_by']!r} is not a {noun}")
    return errors
