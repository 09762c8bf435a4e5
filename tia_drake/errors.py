"""One base for every error a user can fix: `tia` prints its message as one line and exits with code 2.

Each subclass is raised with a message that names the file, option or field and says what was expected.
The subclasses keep their builtin bases (ValueError, RuntimeError) for callers that catch those.
"""


class TiaError(Exception):
    """Bad input or a request that cannot be met; the message is the whole story, one line."""
