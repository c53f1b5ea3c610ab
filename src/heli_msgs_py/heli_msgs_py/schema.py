"""The ``ros2msg`` schema text and type hash of a message type, as rosbag2 writes them (and Foxglove reads
them): from the .msg files and type descriptions the interface packages install, without mcap."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import yaml

__all__ = ["SchemaError", "message_definition", "type_hash", "qos_yaml"]

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string", "wstring"}
_DELIMITER = "=" * 80


class SchemaError(LookupError):
    """A message type whose definition is not installed (or a name that is not a type)."""


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return [Path(p) / "share" for p in prefixes]


def _interface_file(pkg: str, name: str, suffix: str) -> Path:
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise SchemaError(f"no {pkg}/msg/{name}{suffix} under {', '.join(map(str, _share_dirs()))}")


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"not a message type name: {type_name!r} (want pkg/msg/Type)")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Non-primitive field types of a .msg text as ``pkg/Type``, sorted (rosbag2 keeps a std::set)."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = line.split()[0]  # constants and defaults only follow primitive types
        typ = re.sub(r"\[.*\]$", "", typ)
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in _PRIMITIVES:
            continue
        deps.add(typ if "/" in typ else f"{pkg}/{typ}")
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` schema text rosbag2 writes for ``type_name``: the type's .msg file, then
    each dependency once, depth-first, as ``=`` * 80, ``MSG: pkg/Type`` and its .msg text."""
    seen: set[str] = set()

    def text_of(pkg: str, name: str) -> str:
        text = _interface_file(pkg, name, ".msg").read_text()
        out = text
        for dep in _dependencies(pkg, text):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = _split(dep)
            out += f"\n{_DELIMITER}\nMSG: {dep}\n" + text_of(dpkg, dname)
        return out

    return text_of(*_split(type_name))


def type_hash(type_name: str) -> str:
    """``RIHS01_<sha256>`` of ``type_name``, from the type description installed next to its .msg."""
    pkg, name = _split(type_name)
    doc = json.loads(_interface_file(pkg, name, ".json").read_text())
    for h in doc.get("type_hashes", []):
        if h.get("type_name") == f"{pkg}/msg/{name}":
            return h["hash_string"]
    return ""


def qos_yaml(profiles: list[dict]) -> str:
    """``offered_qos_profiles`` as rosbag2 (version 9) writes it in an MCAP channel: a YAML string."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=None).rstrip("\n") if profiles else "[]"
