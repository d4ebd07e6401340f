"""Joint values as people write them on a command line or in a motion CSV.

One parser for every place that reads a joint value from text (``muscle-ros render
--pose``, the cells of an ``eval`` motion CSV), so that they accept the same units:

* a plain number: radians for a revolute or continuous joint, metres for a
  prismatic one (``1.2``, ``-0.05``, ``1e-3``);
* a number with the suffix ``deg``: degrees, converted to radians (``90deg``,
  ``-12.5 deg``).

Non-finite values (``nan``, ``inf``) are refused.
"""
from __future__ import annotations

import math

__all__ = ["DEGREE_SUFFIX", "UNITS_HELP", "parse_joint_value", "parse_number"]

DEGREE_SUFFIX = "deg"
#: How to say what the parser accepts, in messages and help texts.
UNITS_HELP = "rad or m; '90deg' for degrees"


def parse_number(text: str) -> float:
    """A finite plain number. Raises ``ValueError`` saying what was found."""
    raw = str(text).strip()
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"'{raw}' is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"'{raw}' is not a finite number")
    return value


def parse_joint_value(text: str) -> float:
    """A joint value (radians or metres, or degrees with ``deg``) -> radians or metres.

    Raises ``ValueError`` saying what was found and what is accepted.
    """
    raw = str(text).strip()
    number, scale = raw, 1.0
    if raw.lower().endswith(DEGREE_SUFFIX):
        number, scale = raw[:-len(DEGREE_SUFFIX)].strip(), math.pi / 180.0
    try:
        value = float(number)
    except ValueError:
        raise ValueError(f"'{raw}' is not a number ({UNITS_HELP})") from None
    if not math.isfinite(value):
        raise ValueError(f"'{raw}' is not a finite number")
    return value * scale
