"""Reading scenario files: the YAML loader (``1e-4`` is a float, duplicate keys are errors),
``--set key=value`` overrides, where scenario names resolve, and the file paths a scenario holds
(:data:`PATH_KEYS`: trace files, the URDF), made absolute against the scenario file's folder.

Every failure is a :class:`~eaob_teleop.errors.ConfigError` naming the file or the key.
"""

from __future__ import annotations

import copy
import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path

import yaml

from ..errors import ConfigError

__all__ = ["load_yaml", "yaml_error_line", "parse_value", "scenario_dirs", "list_scenarios", "find_scenario",
           "apply_overrides", "set_dotted", "PATH_KEYS", "resolve_paths"]

# --------------------------------------------------------------------------------------------
# YAML: floats like 1e-4 and no duplicate keys
# --------------------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-4`` as a float (YAML 1.2 style) and rejects duplicate keys."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


class _DuplicateKey(ConfigError):
    """A key given twice in one mapping (``where`` is filled in by :func:`load_yaml`)."""

    def __init__(self, key, line: int, column: int, first: int, where: str = "<string>") -> None:
        self.line, self.column, self.first = line, column, first
        super().__init__(str(key), f"duplicate key in {where}, line {line}, column {column} "
                         f"(first given at line {first})", has_value=False)


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:             # an unhashable key ([a, b]: or {a: b}:): SafeLoader's error
            break
        if first is not None:
            mark = key_node.start_mark
            raise _DuplicateKey(key, mark.line + 1, mark.column + 1, first)
        seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(text_or_path) -> object:
    """Parse YAML text or a file with the scenario loader.

    Raises:
        ConfigError: unreadable file, not UTF-8, a syntax error or a duplicate key; one line
            naming the file (``<string>`` for text), the line and the column.
    """
    if isinstance(text_or_path, Path):
        try:
            text = text_or_path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError("", f"cannot read {text_or_path}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError("", f"cannot read {text_or_path}: not UTF-8 text (byte "
                              f"0x{exc.object[exc.start]:02x} at offset {exc.start})") from None
        where = str(text_or_path)
    else:
        text, where = text_or_path, "<string>"
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except _DuplicateKey as exc:
        raise _DuplicateKey(exc.key, exc.line, exc.column, exc.first, where) from None
    except yaml.YAMLError as exc:
        raise ConfigError("", yaml_error_line(exc, where)) from None


def yaml_error_line(exc: yaml.YAMLError, where: str) -> str:
    """One line for a YAML error: ``FILE, line L, column C: YAML syntax error: PROBLEM (CONTEXT
    at line L')`` (PyYAML's own text spans several lines and names ``<unicode string>``)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    text = f"{where}, line {mark.line + 1}, column {mark.column + 1}" if mark is not None else where
    text += f": YAML syntax error: {problem}"
    context = getattr(exc, "context", None)
    if context:
        cmark = getattr(exc, "context_mark", None)
        at = f" at line {cmark.line + 1}, column {cmark.column + 1}" if cmark is not None else ""
        text += f" ({context}{at})"
    return " ".join(text.split())


def parse_value(text: str):
    """An override's value: YAML-parsed (``[1e-4,1e-4]`` -> [0.0001, 0.0001]); bare text stays text."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506
    except yaml.YAMLError:
        return text


# --------------------------------------------------------------------------------------------
# locating scenario files
# --------------------------------------------------------------------------------------------


def scenario_dirs() -> list[Path]:
    """Where scenario names resolve, in order: $EAOB_SCENARIO_PATH (colon-separated), the source
    tree's config/scenarios, and share/eaob_teleop/config/scenarios of the install prefixes."""
    dirs: list[Path] = []
    for entry in os.environ.get("EAOB_SCENARIO_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    dirs.append(Path(__file__).resolve().parents[2] / "config" / "scenarios")
    prefixes = [sys.prefix] + os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    for prefix in prefixes:
        if prefix:
            dirs.append(Path(prefix) / "share" / "eaob_teleop" / "config" / "scenarios")
    out, seen = [], set()
    for d in dirs:
        key = str(d.resolve()) if d.exists() else str(d)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def list_scenarios() -> list[tuple[str, str, Path]]:
    """(name, one-line description, path) of every scenario file found, first directory wins."""
    found: dict[str, tuple[str, str, Path]] = {}
    for d in scenario_dirs():
        if not d.is_dir():
            continue
        for path in sorted(d.glob("*.yaml")):
            name = path.stem
            if name in found:
                continue
            try:
                data = load_yaml(path)
                desc = str(data.get("description", "")) if isinstance(data, dict) else ""
            except ConfigError as exc:
                desc = f"(unreadable: {exc})"
            found[name] = (name, " ".join(desc.split()), path)
    return [found[k] for k in sorted(found)]


def find_scenario(name_or_path: str | os.PathLike) -> Path:
    """The file of a scenario name (config/scenarios/NAME.yaml) or an explicit path."""
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or os.sep in text or path.is_file():
        if not path.is_file():
            raise ConfigError("scenario", "file not found", text)
        return path
    for d in scenario_dirs():
        candidate = d / f"{text}.yaml"
        if candidate.is_file():
            return candidate
    known = ", ".join(n for n, _, _ in list_scenarios()) or "(none found)"
    raise ConfigError("scenario", f"no scenario named {text!r}; known: {known}", has_value=False)


# --------------------------------------------------------------------------------------------
# file paths inside a scenario
# --------------------------------------------------------------------------------------------

#: the dotted keys whose values are file paths (``*`` is any one key): the URDF of ``model: urdf``
#: (unless it is the XML text itself) and a channel's delay trace, one channel for both
#: directions or one per direction
PATH_KEYS = ("model_params.urdf", "channel.delay.file", "channel.*.delay.file")


def resolve_paths(data, base_dir) -> object:
    """``data`` with every relative path of :data:`PATH_KEYS` made absolute against ``base_dir``
    (``~`` expanded), a copy; other values as they are. A scenario file's paths resolve against
    the file's folder, so a run, a validation, a node and a replay find the same file from any
    working directory, and the resolved scenario.yaml they write holds absolute paths."""
    out = copy.deepcopy(data)
    if not isinstance(out, dict):
        return out
    base = Path(base_dir)
    for key in PATH_KEYS:
        for node, last in _nodes(out, key.split(".")):
            value = node[last]
            if not isinstance(value, str) or not value.strip() or value.lstrip().startswith("<"):
                continue                # not a path (XML text, a wrong type: validation's to name)
            path = Path(os.path.expanduser(value))
            if not path.is_absolute():
                node[last] = os.path.normpath(base / path)
    return out


def _nodes(node, parts: list[str]):
    """(mapping, last key) of every match of a dotted pattern; ``*`` matches any key."""
    if not isinstance(node, dict):
        return
    head, rest = parts[0], parts[1:]
    keys = list(node) if head == "*" else [head] if head in node else []
    for k in keys:
        if rest:
            yield from _nodes(node[k], rest)
        else:
            yield node, k


# --------------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------------


def apply_overrides(data: dict, overrides: Iterable[str] | None) -> dict:
    """Apply ``key=value`` overrides (dotted keys, YAML values) to a copy of ``data``."""
    out = copy.deepcopy(data)
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError("--set", "expected key=value", item)
        key, text = item.split("=", 1)
        key = key.strip()
        if not key or any(not part for part in key.split(".")):
            raise ConfigError("--set", "empty key", item)
        set_dotted(out, key, parse_value(text))
    return out


def set_dotted(data: dict, key: str, value) -> None:
    """Set ``data[a][b][...] = value`` for ``key = "a.b..."``; list entries by integer index."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        here = ".".join(parts[: i + 1])
        if isinstance(node, dict):
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
        elif isinstance(node, list):
            idx = _index(here, part, node)
            node = node[idx]
        else:
            raise ConfigError(key, f"cannot set below {'.'.join(parts[:i])!r}, which is not a mapping", node)
    last = parts[-1]
    if isinstance(node, dict):
        node[last] = value
    elif isinstance(node, list):
        node[_index(key, last, node)] = value
    else:
        raise ConfigError(key, f"cannot set below {'.'.join(parts[:-1])!r}, which is not a mapping", node)


def _index(key: str, part: str, node: list) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise ConfigError(key, "list entries are addressed by an integer index", part) from None
    if not -len(node) <= idx < len(node):
        raise ConfigError(key, f"index out of range for a list of {len(node)}", idx)
    return idx
