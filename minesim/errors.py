"""Exception hierarchy of the simulator: one root, one subclass per concern."""


class MinesimError(Exception):
    """Root of every error minesim raises on purpose."""


class ScenarioError(MinesimError, ValueError):
    """A scenario file is invalid. The message names the file, the field and what is allowed."""

    def __init__(self, path: str, field: str, problem: str) -> None:
        self.path = path
        self.field = field
        self.problem = problem
        super().__init__(f"{path}: {field}: {problem}")


class GeometryError(MinesimError, ValueError):
    """A route cannot be built as described (e.g. curvature beyond the vehicle's limit)."""


class OutputExistsError(MinesimError, FileExistsError):
    """An output folder exists and --force was not given."""


class ImageCodecError(MinesimError, ValueError):
    """An image does not encode, or bytes do not decode (minesim.imaging); the message
    names the format and what failed."""
