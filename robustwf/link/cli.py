"""Alias of :mod:`robustwf.commands.serve`, where ``robustwf serve`` now lives.

Kept until :mod:`robustwf.cli` registers ``serve`` from :mod:`robustwf.commands.serve`; the
link layer itself does not use it.
"""

from robustwf.commands.serve import CONTROLLERS, main, register, serve_command
from robustwf.commands.serve import _controller as _controller
from robustwf.commands.serve import _security as _security

__all__ = ["CONTROLLERS", "main", "register", "serve_command"]
