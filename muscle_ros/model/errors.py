"""Errors of scene files: where in the document, what was expected, what was found."""
from __future__ import annotations

import difflib
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scene document.

    path : str
        Where in the document, e.g. ``muscles[2].nodes[0].bone``.
    message : str
        What was expected and what was found, with a suggestion if one fits.
    kind : str
        The error class (``unknown_key``, ``missing_key``, ``type``, ``value``,
        ``reference``, ``duplicate``, ``length``, ``syntax``, ``structure``,
        ``file``); tests and tools can switch on it.
    """

    path: str
    message: str
    kind: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class SceneError(ValueError):
    """A scene document that cannot be used; ``problems`` lists every problem found."""

    def __init__(self, problems: list[Problem], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        lines = [f"{head}{len(self.problems)} problem(s) in scene"]
        lines += [f"  {p}" for p in self.problems]
        super().__init__("\n".join(lines))


def suggest(name: str, choices) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest of ``choices``, or ``""``."""
    match = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean '{match[0]}'?" if match else ""
