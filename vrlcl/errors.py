"""User-facing errors: one line, naming the file and line where there is one.

The CLI turns a :class:`VrlclError` into ``vrlcl: error: <message>`` and exit status 2.
"""


class VrlclError(Exception):
    """An error in the user's input (scene, options, files), reported without a traceback."""

    def __init__(self, message, file=None, line=None):
        self.message = message
        self.file = str(file) if file is not None else None
        self.line = line
        super().__init__(str(self))

    def __str__(self):
        where = ""
        if self.file is not None:
            where = self.file + (f":{self.line}" if self.line is not None else "") + ": "
        return where + self.message
