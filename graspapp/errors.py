"""The one exception root of graspapp.

Exceptions are for misuse and broken environments; expected failures (no IK, no plan,
slipped) are data in a per-stage result. Messages state the value seen and what was
expected, so the CLI can print them as one line.
"""


class GraspAppError(Exception):
    """Root of every error graspapp raises on purpose."""


class InputError(GraspAppError):
    """Bad user input: a file, an array, a name or a value that cannot be used."""


class ConfigError(GraspAppError):
    """A configuration file or override that does not match the schema."""


class UnknownNameError(GraspAppError):
    """A registry lookup for a name that is not registered."""

    def __init__(self, kind: str, name: str, known: list[str]):
        super().__init__(f"unknown {kind} '{name}'; valid: {', '.join(sorted(known))}")
        self.kind, self.name, self.known = kind, name, sorted(known)

    def __reduce__(self):  # picklable, so a worker process can report it
        return type(self), (self.kind, self.name, self.known)
