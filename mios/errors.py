"""One exception root for the whole project, with specific subclasses.

Every error that crosses a module boundary is a :class:`MiosError`. Third-party errors are
converted where they enter (``raise ... from exc``). Each error can describe itself as a JSON-ready
``data`` object for the command interface (what was wrong and what would have been valid).
"""

from __future__ import annotations

from typing import Any


class MiosError(Exception):
    """Root of all mios errors. ``code`` is a stable machine-readable name."""

    code = "mios_error"

    def __init__(self, message: str, **data: Any) -> None:
        super().__init__(message)
        self.message = message
        self.data: dict[str, Any] = dict(data)

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, **self.data}


class ConfigError(MiosError):
    """A configuration file or command-line option is invalid."""

    code = "config_error"


class ValidationError(MiosError):
    """A value given by a client or a file is invalid.

    ``field`` names the offending field, ``valid`` says what would have been accepted.
    """

    code = "invalid_value"

    def __init__(self, field: str, message: str, valid: Any = None, **data: Any) -> None:
        super().__init__(f"{field}: {message}", field=field, **data)
        if valid is not None:
            self.data["valid"] = valid
        self.field = field


class ModelError(MiosError):
    """The robot model could not be built or evaluated."""

    code = "model_error"


class BodyError(MiosError):
    """The robot body (simulated or real) refused or failed an operation."""

    code = "body_error"


class SafetyError(MiosError):
    """A safety stage or reflex stopped the robot."""

    code = "safety_stop"


class SkillError(MiosError):
    """A skill could not be built or ended in its error state."""

    code = "skill_error"


class TaskError(MiosError):
    """A task could not be started, or its id is unknown."""

    code = "task_error"


class StoreError(MiosError):
    """Memory (short- or long-term store) failed."""

    code = "store_error"


class StoreUnavailable(StoreError):
    """The long-term store cannot be reached right now (writes are queued)."""

    code = "store_unavailable"


class InterfaceError(MiosError):
    """A transport-level failure of the command interface."""

    code = "interface_error"


class AuthError(InterfaceError):
    """A call came without the configured token, or with a wrong one."""

    code = "unauthorized"


class LearningError(MiosError):
    """The learning service failed (bad problem file, no healthy agent, ...)."""

    code = "learning_error"
