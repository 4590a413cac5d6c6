"""Parsed TOML ↔ the frozen dataclasses declared with :mod:`confschema.fields`.

:func:`parse` validates a whole file (unknown keys and sections are errors, a missing key takes its
declared default or is an error, every bad value is one line naming the file, the key, the value and
the allowed range); :func:`to_dict` turns a validated object back into plain TOML data (for
:func:`confschema.toml_files.dumps`); :func:`spec_fields` lists a class's declared keys (for the docs).

Renamed keys: a class attribute ``RENAMED = {"old": ("new", {"old value": "new value"})}`` turns an old
spelling into a one-line error naming the new key (and the new value when the old one is mapped).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterator, Mapping

from confschema.fields import META, REQUIRED, Array, ConfigError, Invalid, Spec, Table


def spec_fields(cls: type) -> Iterator[tuple[dataclasses.Field, Any]]:
    """(field, its Spec | Table | Array) for each declared key of ``cls``, in declaration order."""
    for f in dataclasses.fields(cls):
        if META in f.metadata:
            yield f, f.metadata[META]


def has_required(cls: type) -> bool:
    return any(f.default is REQUIRED and isinstance(s, Spec) for f, s in spec_fields(cls))


def _where(path: tuple[str, ...]) -> str:
    return f"[{'.'.join(path)}] " if path else ""


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.seen: dict[str, Any] = {}          # dotted key -> validated value (for `when`)

    def fail(self, where: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}{msg}")

    def table(self, cls: type, node: Mapping[str, Any], path: tuple[str, ...], where: str) -> dict:
        self.unknown_keys(cls, node, path, where)
        out: dict[str, Any] = {}
        for f, spec in spec_fields(cls):
            if isinstance(spec, Spec):
                out[f.name] = self.key(f, spec, node, where)
                self.seen[".".join((*path, f.name))] = out[f.name]
            elif isinstance(spec, Table):
                out[f.name] = self.sub_table(f.name, spec, node.get(f.name), (*path, f.name))
            else:
                out[f.name] = self.array(f.name, spec, node[f.name] if f.name in node else [], where)
        return out

    def unknown_keys(self, cls: type, node: Mapping[str, Any], path: tuple[str, ...], where: str) -> None:
        known = [f.name for f, _ in spec_fields(cls)]
        renamed = getattr(cls, "RENAMED", {})
        for k in node:
            if k in renamed:
                new, values = renamed[k]
                old_v = node[k]
                hint = f" = {values[old_v]!r}" if isinstance(old_v, str) and old_v in values else ""
                raise self.fail(where, f"{k} = {old_v!r}: renamed, write {new}{hint} instead")
        extra = sorted(k for k in node if k not in known)
        if extra:
            k = extra[0]
            if not path and isinstance(node[k], Mapping):
                raise self.fail("", f"unknown section [{k}] (expected one of {', '.join(known)})")
            raise self.fail(where, f"unknown key {k!r} (expected one of {', '.join(known)})")

    def key(self, f: dataclasses.Field, spec: Spec, node: Mapping[str, Any], where: str) -> Any:
        if f.name not in node:
            if f.default is REQUIRED:
                raise self.fail(where, f"missing key {f.name!r}")
            return f.default
        value = node[f.name]
        try:
            return spec.check(value)
        except Invalid as bad:
            if bad.index is not None:
                raise self.fail(where, f"{f.name}[{bad.index}] = {bad.item!r}: {bad.reason}") from None
            raise self.fail(where, f"{f.name} = {value!r}: {bad.reason}") from None

    def sub_table(self, name: str, spec: Table, node: Any, path: tuple[str, ...]) -> Any:
        label = f"[{'.'.join(path)}]"
        if spec.when is not None:
            dotted, wanted = spec.when
            if dotted not in self.seen:
                raise TypeError(f"schema: {label} depends on {dotted}, which is not declared before it")
            if self.seen[dotted] != wanted:
                if node is not None:
                    sec, _, key = dotted.rpartition(".")
                    raise self.fail("", f"{label} given but [{sec}] {key} = {self.seen[dotted]!r}")
                return None
        if node is None:
            if has_required(spec.cls):
                raise self.fail("", f"missing section {label}")
            node = {}
        if not isinstance(node, Mapping):
            raise self.fail("", f"{label} must be a table, got {node!r}")
        return spec.cls(**self.table(spec.cls, node, path, _where(path)))

    def array(self, name: str, spec: Array, node: Any, where: str) -> tuple:
        if not isinstance(node, list):
            raise self.fail(where, f"{name} = {node!r}: expected an array of tables [[{name}]]")
        out = []
        for i, item in enumerate(node):
            at = f"[[{name}]][{i}] "
            if not isinstance(item, Mapping):
                raise self.fail(at, f"= {item!r}: expected a table")
            out.append(spec.cls(**self.table(spec.cls, item, (), at)))
        return tuple(out)


def parse(cls: type, data: Any, where: str = "<config>", extra: Mapping[str, Any] | None = None) -> Any:
    """Validate parsed TOML ``data`` into ``cls`` (the file's top-level class); ``where`` names the file in
    messages. ``extra``: the values of the class's undeclared fields (e.g. the source path).
    Raises ConfigError (one line)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a TOML table at the top level")
    return cls(**_Parser(where).table(cls, data, (), ""), **(extra or {}))


def parse_table(cls: type, data: Mapping[str, Any], source: str, path: tuple[str, ...]) -> Any:
    """Validate one table ``data`` (at ``[path]`` of file ``source``) into ``cls``."""
    return cls(**_Parser(source).table(cls, data, path, _where(path)))


def to_dict(obj: Any) -> dict[str, Any]:
    """A validated object as plain TOML data: tuples as lists, absent (None) tables and keys left out (TOML
    has no null: an absent optional key reads back as its default, None)."""
    out: dict[str, Any] = {}
    for f, spec in spec_fields(type(obj)):
        v = getattr(obj, f.name)
        if isinstance(spec, Table):
            if v is not None:
                out[f.name] = to_dict(v)
        elif isinstance(spec, Array):
            out[f.name] = [to_dict(x) for x in v]
        elif v is not None:
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out
