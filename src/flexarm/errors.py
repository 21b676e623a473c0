"""User-facing errors: each prints as one line naming the file, the key or option and what was expected."""

from __future__ import annotations

__all__ = ["FlexarmError", "ArmFileError", "OptionError", "ModelError"]


class FlexarmError(Exception):
    """Base of every error caused by the user's input; the CLI prints it as one line and exits 2."""

    exit_status = 2

    def one_line(self) -> str:
        """The message on a single line (newlines folded)."""
        return " ".join(str(self).split())


class ArmFileError(FlexarmError, ValueError):
    """A problem in an arm file: ``ArmFileError(path, key_path, message)``.

    Prints as ``arm.toml: link[2].tip.mass = -1.0: expected a finite number >= 0``.
    """

    def __init__(self, path: str | None, key: str | None, message: str):
        self.path, self.key, self.message = path, key, message
        where = ": ".join(part for part in (path, key) if part)
        super().__init__(f"{where}: {message}" if where else message)


class OptionError(FlexarmError, ValueError):
    """A bad argument: ``OptionError('t_end', -1.0, 'expected a finite end time > 0 s')``.

    The library names its Python parameter; the command line shows the flag it came from
    (:mod:`flexarm.cli.flags`), so ``t_end`` reaches a shell user as the flag ``t-end``."""

    def __init__(self, option: str, value: object, expected: str):
        self.option, self.value, self.expected = option, value, expected
        super().__init__(f"{option} {value!s}: {expected}")

    def renamed(self, option: str) -> "OptionError":
        """The same error under another name for its parameter (a flag, a file key)."""
        error = OptionError(option, self.value, self.expected)
        error.__cause__ = self.__cause__
        return error


class ModelError(FlexarmError):
    """A request the model cannot answer (singular mass matrix, non-finite state, out of reach)."""
