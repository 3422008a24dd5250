"""A stand-in for ROS 2's `launch` package, just large enough to evaluate
launch-scripts/sextant.launch.py without ROS 2 installed: PyPI has no `ros-jazzy-launch` wheel.

It records what the launch description would run (each ExecuteProcess's command and working
directory, the Shutdown-on-exit handler) so the interop suite starts exactly those processes
with exactly those arguments. It executes nothing itself; only launch_commands.py uses it.
"""


class LaunchDescription:
    def __init__(self, entities):
        self.entities = list(entities)


class LaunchContext:
    def __init__(self, arguments):
        self.launch_configurations = dict(arguments)
