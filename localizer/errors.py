"""Exception hierarchy of the localizer: one root, one subclass per concern."""


class LocalizerError(Exception):
    """Root of every error the localizer raises on purpose."""


class InputError(LocalizerError, ValueError):
    """A sensor sample or parameter is malformed (non-finite, out of order, out of range)."""


class MapError(LocalizerError, ValueError):
    """A prior map file is missing, malformed or inconsistent."""


class DatasetError(LocalizerError, ValueError):
    """A recorded dataset is missing, malformed or inconsistent."""


class BagError(DatasetError):
    """A rosbag2 bag cannot be written as asked, or read: missing, malformed, or not matching
    its topic map; the message names the bag file or the topic."""


class MissingExtraError(LocalizerError, ImportError):
    """An optional part needs a library that is not installed; the message names the pip
    extra of ``minesim-localizer`` that installs it."""
