"""The library's exceptions. The CLI turns every ``MtimdpError`` into a one-line message, exit 2."""

from __future__ import annotations


class MtimdpError(Exception):
    """Base class: a problem the user can fix (bad input, missing tool), never a bug."""


class ConfigError(MtimdpError):
    """A config value is invalid. Message shape: ``FILE: KEY: expected ALLOWED, got RECEIVED``."""

    def __init__(self, key: str, allowed: str, received: object = None, *, source: str = ""):
        self.key, self.allowed, self.received, self.source = key, allowed, received, source
        got = "" if received is None else f", got {_show(received)}"
        prefix = f"{source}: " if source else ""
        super().__init__(f"{prefix}{key}: expected {allowed}{got}")

    def __reduce__(self):  # picklable, so that errors cross process boundaries (batch --jobs)
        return (_config_error, (self.key, self.allowed, self.received, self.source))


class InputError(MtimdpError):
    """A data file (samples, PRISM model, controller) is malformed; names file and line."""

    def __init__(self, path: object, message: str, line: int | None = None):
        self.path, self.message, self.line = path, message, line
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self):
        return (type(self), (self.path, self.message, self.line))


class ModelError(MtimdpError):
    """An interval MDP violates an invariant (negative bound, infeasible row, ...)."""


class BackendError(MtimdpError):
    """An external solver (PRISM, Storm) is missing or failed."""


class Text(str):
    """A description of what was received (shown without quotes), e.g. ``Text("nothing")``."""


def _show(value: object, limit: int = 80) -> str:
    text = str(value) if isinstance(value, Text) else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _config_error(key: str, allowed: str, received: object, source: str) -> ConfigError:
    return ConfigError(key, allowed, received, source=source)
