"""ROS 2 launch file for Sextant's graph, for users who have ROS 2 (`ros2 launch`).

    ros2 launch launch-scripts/sextant.launch.py [frames:=100] [rate_hz:=10] [algorithms:=cog,gauss_fit]

Sextant's nodes are plain executables (no colcon package needed): this file runs them from
SEXTANT_BIN (default: target/release beside this file's checkout). With `algorithms` empty there is
one chain at the root namespace; with a list, one centroider/estimator/evaluator chain per
algorithm under /alg/NAME, as launch-scripts/side-by-side does. ROS_DOMAIN_ID is honoured by the
nodes. The same graph without ROS 2: launch-scripts/graph.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _bin(name):
    return os.path.join(os.environ.get("SEXTANT_BIN", os.path.join(ROOT, "target", "release")), name)


def _chain(ns, algorithm, tf=True):
    remap = []
    if ns:
        remap = ["-r", f"__ns:={ns}", "-r", "star_tracker/image:=/star_tracker/image",
                 "-r", "star_tracker/camera_info:=/star_tracker/camera_info",
                 "-r", "star_tracker/truth:=/star_tracker/truth"]
    centroider = [_bin("centroider"), "--ros-args", *remap]
    if algorithm:
        centroider += ["-p", f"algorithm:={algorithm}"]
    return [
        ExecuteProcess(cmd=centroider, cwd=ROOT, output="screen", sigterm_timeout="5"),
        # One estimate of the sensor frame in the TF tree: the first chain's.
        ExecuteProcess(cmd=[_bin("attitude_estimator"), "--ros-args", *remap,
                            *([] if tf else ["-p", "tf.publish:=false"])], cwd=ROOT, output="screen"),
        ExecuteProcess(cmd=[_bin("evaluator"), "--ros-args", *remap], cwd=ROOT, output="screen"),
    ]


def _graph(context):
    frames = LaunchConfiguration("frames").perform(context)
    rate = LaunchConfiguration("rate_hz").perform(context)
    algorithms = [a for a in LaunchConfiguration("algorithms").perform(context).split(",") if a]
    actions = []
    if algorithms:
        for i, a in enumerate(algorithms):
            actions += _chain(f"/alg/{a}", a, tf=i == 0)
    else:
        actions += _chain(None, None)
    chains = max(1, len(algorithms))
    sim = ExecuteProcess(
        cmd=[_bin("sky_simulator"), "--ros-args", "-p", f"frames:={frames}", "-p", f"rate_hz:={rate}",
             "-p", f"wait_for_subscribers:={chains}"],
        cwd=ROOT, output="screen")
    actions.append(sim)
    # When the simulator has published its frames, stop the graph.
    actions.append(RegisterEventHandler(OnProcessExit(target_action=sim, on_exit=[Shutdown(reason="simulation done")])))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("frames", default_value="100", description="frames to simulate (0: until Ctrl-C)"),
        DeclareLaunchArgument("rate_hz", default_value="10", description="frame rate"),
        DeclareLaunchArgument("algorithms", default_value="", description="side by side: comma-separated algorithms"),
        OpaqueFunction(function=_graph),
    ])
