"""The one exception type that reaches the user as a one-line message."""


class PitchlabError(Exception):
    """Bad input or a failed precondition, reported as one line and exit status 2.

    The message names the file, field or value at fault and what is allowed.
    """
