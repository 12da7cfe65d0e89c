"""Typed exceptions. The library raises these; only the CLI turns them into exit codes."""

from __future__ import annotations


class QuadrobustError(Exception):
    """Base class of every error quadrobust raises on purpose."""


class ConfigError(QuadrobustError):
    """A configuration file or argument is invalid.

    The message always names the source (file or argument), the key where known, the line where
    the parser gives one, and what was expected.
    """

    def __init__(self, source: str, message: str, key: str | None = None, line: int | None = None):
        self.source = source
        self.key = key
        self.line = line
        self.detail = message
        where = source
        if line is not None:
            where += f", line {line}"
        if key:
            where += f", key '{key}'"
        super().__init__(f"{where}: {message}")


class ExpressionError(QuadrobustError):
    """An expression string is outside the whitelist or malformed (wrapped into ConfigError by loaders)."""


class PartError(QuadrobustError, ValueError):
    """A registered part (a plugin's controller or plant, say) gave the engine something it
    cannot use: the message names the part, the function and what was expected. A ValueError
    too, as these checks raised before."""


class OutputExistsError(QuadrobustError):
    """An output folder exists and overwriting was not asked for."""


class PublishError(QuadrobustError):
    """A complete result could not be published at its output (the target appeared meanwhile);
    the message says where the result was kept."""


class WriteError(QuadrobustError):
    """Writing an output failed (disk full, permission denied); nothing was published."""
