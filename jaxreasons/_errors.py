"""The one exception type for bad input, so the CLI can turn it into a single line and exit 2."""


class InputError(ValueError):
    """Bad input: the message names the field and says what was expected.

    **Arguments:**

    - `field`: dotted path of the offending field, e.g. ``candidates.T1.x``.
    - `expected`: what a valid value looks like.
    - `got`: optional short description of what was found.
    """

    def __init__(self, field: str, expected: str, got: str | None = None):
        self.field = field
        self.expected = expected
        self.got = got
        message = f"{field}: expected {expected}"
        if got is not None:
            message += f", got {got}"
        super().__init__(message)

    def __reduce__(self):
        # Rebuilt from its three parts, so the error survives pickling (worker processes).
        return (type(self), (self.field, self.expected, self.got))
