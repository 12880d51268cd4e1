"""The csfd package's exception tree."""


class CsfdError(Exception):
    """Root of every error csfd raises on purpose."""


class ConfigError(CsfdError, ValueError):
    """A configuration file is missing, malformed, or holds a value that is not allowed.

    The message always names the file, the key (none for a problem of the whole file) and
    what was expected.
    """

    def __init__(self, file: str, key: str, expected: str) -> None:
        self.file = file
        self.key = key
        self.expected = expected
        super().__init__(f"{file}: {key}: {expected}" if key else f"{file}: {expected}")


class UsageError(CsfdError):
    """The command line asked for something that cannot be done (exit code 2)."""
