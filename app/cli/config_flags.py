"""Command-line flags generated from a config dataclass: one per scalar field (int, float,
str), named after it (`batch_size` -> `--batch-size`), its documentation as the help and its
choices as argparse's. A flag not given is left out, so whoever builds the config from the
values fills in the rest, as it does for an API request."""

from __future__ import annotations

import argparse
from dataclasses import fields
from typing import get_type_hints

SCALARS = (int, float, str)


def _scalar_fields(config: type) -> list[tuple[str, type, dict]]:
    hints = get_type_hints(config)
    return [(f.name, hints[f.name], f.metadata) for f in fields(config) if hints[f.name] in SCALARS]


def add_config_flags(parser: argparse.ArgumentParser, config: type, required: tuple[str, ...] = ()) -> None:
    for name, kind, metadata in _scalar_fields(config):
        parser.add_argument("--" + name.replace("_", "-"), dest=name, type=kind, required=name in required,
                            choices=metadata.get("choices"), help=metadata.get("help"))


def config_values(args: argparse.Namespace, config: type) -> dict:
    """The fields of `config` given on the command line."""
    return {name: getattr(args, name) for name, _, _ in _scalar_fields(config) if getattr(args, name) is not None}
