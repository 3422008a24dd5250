"""The substitution sextant.launch.py uses (see launch/__init__.py)."""


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]
