"""One exception root for wisp-hmi, one subclass per pipeline stage.

Every message says what to do, in one line, so that the command line can print it
without a traceback.
"""


class HmiError(Exception):
    """Root of every error wisp-hmi raises on purpose."""


class SourceError(HmiError):
    """A sensor source (serial port, capture, log, simulator) cannot be used."""


class ProtocolError(HmiError):
    """Bytes or records do not follow the documented WISP formats."""


class RecordingError(HmiError):
    """A recording log cannot be written or read."""


class SimulationError(HmiError):
    """The simulator was asked for something it cannot do."""


class CalibrationError(HmiError):
    """A calibration cannot be fitted, stored or applied; the message says why and what to do."""


class ActionError(HmiError):
    """A binding, key name or pointer setting cannot be acted on."""


class OutputError(HmiError):
    """An output backend cannot send input; the message says how to make it work."""


class OutputFileError(HmiError):
    """An output file cannot be written where it was asked for, or would replace something."""


class SessionCut(HmiError):
    """A guided session that ended before its plan was through (Ctrl-C, or the source ended):
    ``kept`` says, line by line, what was kept; the command exits 130 when the user
    interrupted it, else 2."""

    def __init__(self, message: str, kept: list[str], interrupted: bool):
        super().__init__(message)
        self.kept = kept
        self.interrupted = interrupted
