"""The config reference, made from the schema itself: one Markdown table per config dataclass, with each field's
type, default and the comment written beside it, so the documentation cannot drift from the code.

    python -m torchrl_lb.trainer.reference > reference.md

The documentation site's build (``docs/site_hooks/hooks.py``) writes it into ``config-reference.md``.
"""

from __future__ import annotations

import dataclasses
import enum
import inspect
import re
import typing

from omegaconf import MISSING

from torchrl_lb.trainer.ranges import declared_range

__all__ = ["config_reference", "field_comments"]

_FIELD = re.compile(r"^\s+(\w+)\s*:")


def field_comments(cls: type) -> dict[str, str]:
    """The comment of each field of dataclass ``cls``: the one at the end of its line, after the full-line comments
    just above it."""
    comments: dict[str, str] = {}
    above: list[str] = []
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            above.append(stripped.lstrip("#").strip())
            continue
        match = _FIELD.match(line)
        if match and not stripped.startswith(("def ", "return")):
            trailing = line.split("  # ", 1)[1].strip() if "  # " in line else ""
            comments[match.group(1)] = " ".join([*above, trailing]).strip()
        above = []
    return comments


def _type_name(annotation) -> str:
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return " \\| ".join(member.value for member in annotation)
    if isinstance(annotation, str):
        return annotation.replace("typing.", "")
    origin = typing.get_origin(annotation)
    if origin is typing.Union:
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        inner = ", ".join(_type_name(a) for a in args)
        single_enum = len(args) == 1 and isinstance(args[0], type) and issubclass(args[0], enum.Enum)
        return f"{inner} \\| null" if single_enum else f"Optional[{inner}]"
    if origin is not None:
        return f"{getattr(origin, '__name__', str(origin))}[{', '.join(_type_name(a) for a in typing.get_args(annotation))}]"
    return getattr(annotation, "__name__", str(annotation))


def _default(field: dataclasses.Field) -> str:
    if field.default is not dataclasses.MISSING:
        value = field.default
    elif field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
        if dataclasses.is_dataclass(value):
            return f"(the `{type(value).__name__}` below)"
    else:
        return "required"
    if isinstance(value, enum.Enum):
        value = value.value
    if value is MISSING or value == "???":
        return "required"
    return f"`{value!r}`".replace("|", "\\|")


def _table(cls: type, title: str, skip: set[str] = frozenset()) -> str:
    """``cls``'s fields but those in ``skip``, their comments taken from ``cls`` and the dataclasses it extends."""
    doc = inspect.getdoc(cls) or ""
    lines = [
        f"## {title}",
        "",
        f"`{cls.__module__}.{cls.__qualname__}`",
        "",
        doc.replace("``", "`"),
        "",
        "| key | type | default | range | what |",
        "|---|---|---|---|---|",
    ]
    comments: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if dataclasses.is_dataclass(base) and base.__module__.startswith("torchrl_lb"):
            comments.update({key: text for key, text in field_comments(base).items() if text})
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        if not field.init or field.name.startswith("_") or field.name in skip:
            continue
        text = comments.get(field.name, "").replace("|", "\\|")
        allowed = declared_range(cls, field.name)
        lines.append(
            f"| `{field.name}` | `{_type_name(hints.get(field.name, field.type))}` | {_default(field)} | "
            f"{'' if allowed is None else f'`{allowed}`'} | {text} |"
        )
    return "\n".join(lines) + "\n"


def _capabilities(cls: type) -> str:
    """One line under an algorithm's table: what it can do, the ``ClassVar`` attributes of its config, which the
    methods' and the combination checks read."""
    from torchrl_lb.trainer.config import AlgoConfig

    names = [
        name for name, hint in typing.get_type_hints(AlgoConfig).items() if typing.get_origin(hint) is typing.ClassVar
    ]
    values = ", ".join(f"`{name}`: {'yes' if getattr(cls, name) else 'no'}" for name in names)
    return f"\nWhat it can do (class attributes, not keys): {values}.\n"


def config_reference() -> str:
    """The reference of every config group: the root, env, each algorithm, each method, collector, logger, buffer,
    checkpoint, evaluation and compile, in that order."""
    from torchrl_lb.trainer import config as schema
    from torchrl_lb.trainer.methods import METHODS

    sections = [_table(schema.TrainConfig, "The run (root keys)"), _table(schema.EnvConfig, "env")]
    sections.append(_table(schema.AlgoConfig, "algo: what every algorithm has"))
    base_fields = {field.name for field in dataclasses.fields(schema.AlgoConfig)}
    for name, cls in schema.ALGORITHM_CONFIGS.items():  # each algorithm's own keys (and its defaults of the rest)
        changed = {
            field.name
            for field in dataclasses.fields(cls)
            if field.name in base_fields
            and _default(field) == _default(schema.AlgoConfig.__dataclass_fields__[field.name])
        }
        sections.append(_table(cls, f"algo={name}", skip=changed) + _capabilities(cls))
    for name, cls in METHODS.items():
        sections.append(_table(cls, f"method={name}"))
    for cls, title in (
        (schema.CollectorConfig, "collector"),
        (schema.LoggerConfig, "logger"),
        (schema.BufferConfig, "buffer"),
        (schema.CheckpointConfig, "checkpoint"),
        (schema.EvalConfig, "eval"),
        (schema.CompileConfig, "compile"),
    ):
        sections.append(_table(cls, title))
    return "\n".join(sections)


if __name__ == "__main__":
    print(config_reference())
