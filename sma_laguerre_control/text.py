"""Text helpers shared by the libraries and the command-line tools."""


def one_line(message: object) -> str:
    """Return a message on one line: runs of whitespace, newlines included, become a space."""
    return ' '.join(str(message).split())
