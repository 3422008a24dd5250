#!/usr/bin/env python3
"""Evaluate a ROS 2 launch file with the `launch` stand-in of launch_shim/ and print, as JSON, the
processes it would start: [{"cmd": [...], "cwd": ..., "shutdown_on_exit": bool}, ...].

    launch_commands.py launch-scripts/sextant.launch.py frames:=40 rate_hz:=10

Launch arguments not given take their declared defaults, as `ros2 launch` does.
"""
import importlib.util
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "launch_shim"))
import launch  # noqa: E402  (the shim)
from launch.actions import (DeclareLaunchArgument, ExecuteProcess, OpaqueFunction,  # noqa: E402
                            RegisterEventHandler, Shutdown)


def main():
    path, overrides = sys.argv[1], dict(a.split(":=", 1) for a in sys.argv[2:])
    spec = importlib.util.spec_from_file_location("launch_file", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    args = {}
    for e in desc.entities:
        if isinstance(e, DeclareLaunchArgument):
            args[e.name] = e.default_value
    unknown = set(overrides) - set(args)
    if unknown:
        sys.exit(f"unknown launch arguments: {sorted(unknown)} (declared: {sorted(args)})")
    args.update(overrides)
    context = launch.LaunchContext(args)
    actions = []
    for e in desc.entities:
        if isinstance(e, OpaqueFunction):
            actions.extend(e.function(context))
        elif not isinstance(e, DeclareLaunchArgument):
            actions.append(e)
    shutdown_on = set()
    for a in actions:
        if isinstance(a, RegisterEventHandler) and any(isinstance(x, Shutdown) for x in a.handler.on_exit):
            shutdown_on.add(id(a.handler.target_action))
    out = [{"cmd": a.cmd, "cwd": a.cwd, "shutdown_on_exit": id(a) in shutdown_on}
           for a in actions if isinstance(a, ExecuteProcess)]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
