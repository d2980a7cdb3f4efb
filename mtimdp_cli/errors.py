"""The library's exceptions. The CLI turns every ``MtimdpError`` into a one-line message, exit 2."""

from __future__ import annotations

#: The remedies a message may name, by key: how Python callers and how the command line say
#: it. A library message names a remedy with :func:`option`; ``str(exc)`` gives the Python
#: words, :meth:`MtimdpError.cli_message` the command line's (the CLI adds its flags).
OPTIONS: dict[str, tuple[str, str]] = {
    "out": ("another `out`", "another --out"),
    # --prism-dir's files are refused as --out's were (the command's words stay as they were)
    "prism_dir": ("another `prism_dir`", "another --out"),
    "force": ("force=True", "--force"),
    "budget": ("`budget`", "--max-memory"),
    "no_budget": ("budget='none'", "--max-memory none"),
    "horizon": ("a horizon", "--horizon"),
    "goal": ("the goal label", "--goal"),
    "avoid": ("the avoid label", "--avoid"),
    "bundled": ("the bundled engine (backend='bundled')", "the bundled engine (--backend bundled)"),
    "storm": ("Storm (backend='storm')", "Storm (--backend storm)"),
    "model_imdp": ("model='imdp'", "--model imdp"),
    "prism": ("the PRISM executable (`prism`)", "--prism PATH"),
    "write_prism": ("prism=True", "--prism"),
    "no_prism": ("prism=False", "--no-prism"),
    "prism_elsewhere": ("another `prism_dir`", "--prism-dir"),
}
_MARK = "\x1f"


def option(key: str) -> str:
    """A remedy named in a message, rendered by context (see :data:`OPTIONS`)."""
    if key not in OPTIONS:
        raise KeyError(key)
    return f"{_MARK}{key}{_MARK}"


def rendered(text: str, cli: bool = False) -> str:
    """``text`` with every :func:`option` mark in the words of Python or of the CLI."""
    if _MARK not in text:
        return text
    parts = text.split(_MARK)
    for i in range(1, len(parts), 2):
        parts[i] = OPTIONS[parts[i]][1 if cli else 0]
    return "".join(parts)


class Note(str):
    """A warning that names remedies (:func:`option`): the string is in Python's words,
    ``.cli`` in the command line's."""

    cli: str

    def __new__(cls, text: str) -> Note:
        note = super().__new__(cls, rendered(text))
        note.cli = rendered(text, cli=True)
        return note


class MtimdpError(Exception):
    """Base class: a problem the user can fix (bad input, missing tool), never a bug.

    ``str(exc)`` names remedies in Python's words; :meth:`cli_message` in the command line's.
    """

    def __str__(self) -> str:
        return rendered(super().__str__())

    def cli_message(self) -> str:
        return rendered(super().__str__(), cli=True)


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
