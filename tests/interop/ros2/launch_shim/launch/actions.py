"""The actions sextant.launch.py uses (see launch/__init__.py)."""


class DeclareLaunchArgument:
    def __init__(self, name, default_value=None, description=""):
        self.name, self.default_value, self.description = name, default_value, description


class ExecuteProcess:
    def __init__(self, cmd, cwd=None, output=None, **kwargs):
        self.cmd, self.cwd, self.output, self.kwargs = [str(c) for c in cmd], cwd, output, kwargs


class OpaqueFunction:
    def __init__(self, function):
        self.function = function


class RegisterEventHandler:
    def __init__(self, handler):
        self.handler = handler


class Shutdown:
    def __init__(self, reason=""):
        self.reason = reason
