"""The optional extras a command may need, and the error that names the one to install.

The onboard service (`serve`, `plan`, `mission`, `upload`, `status`) needs only the base
package. The simulator's JSBSim has no wheels for linux-aarch64 (the companion computers), so
it is the `[sitl]` extra, which `sitl` and `demo` check for before they start.
"""

from __future__ import annotations

import importlib.util

from tigris_companion.errors import ExitCode, TigrisError

EXTRA_MODULES = {"sitl": "jsbsim"}  # extra -> the module it installs


class MissingExtraError(TigrisError):
    """A command needs an optional extra that is not installed."""

    exit_code = ExitCode.MISSING_EXTRA

    def __init__(self, extra: str, module: str):
        self.extra = extra
        super().__init__(f"this command needs the [{extra}] extra ({module} is not installed): "
                         f"pip install 'tigris-companion[{extra}]'")


def require_extra(extra: str) -> None:
    """Raise MissingExtraError unless the extra's module can be imported."""
    module = EXTRA_MODULES[extra]
    if importlib.util.find_spec(module) is None:
        raise MissingExtraError(extra, module)
