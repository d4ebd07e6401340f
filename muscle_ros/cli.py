"""The ``muscle-ros`` command: check, eval, bench, demo, node.

Each subcommand is a thin wrapper over the scene (``muscle_ros.Scene``: the core
``muscle_ros.model`` with the file adapters ``muscle_ros.io``) or the ROS glue
(``muscle_ros.ros``); ROS is imported only by the subcommands that need it.
"""
from __future__ import annotations

import argparse
import os
import sys

from .model.errors import SceneError
from .io.units import UNITS_HELP
from .model.spec import SOLVER_MODES


def _scene_arg(p: argparse.ArgumentParser):
    p.add_argument("scene", nargs="?", default=None,
                   help="scene YAML file (default: the bundled arm scene)")


def _resolve_scene(path):
    from .io.bundled import bundled_scene_path
    return path or bundled_scene_path()


def cmd_check(args) -> int:
    from .io.scene_file import load_scene_file
    from .summary import rest_update_problems, rest_update_summary, scene_summary
    try:
        path = _resolve_scene(args.scene)
        spec = load_scene_file(path)
        problems, result, scene = rest_update_problems(spec)
    except FileNotFoundError as exc:
        print(f"muscle-ros check: {exc}", file=sys.stderr)
        return 1
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 1
    if problems:
        print(SceneError(problems, path), file=sys.stderr)
        return 1
    print(scene_summary(spec, path))
    print(rest_update_summary(scene, result))
    return 0


def cmd_eval(args) -> int:
    from .evaluate import evaluate_motion
    try:
        evaluate_motion(_resolve_scene(args.scene), args.motion, args.out, mode=args.mode,
                        rate=args.rate, progress=not args.quiet)
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 1
    except (OSError, ValueError) as exc:
        print(f"muscle-ros eval: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_sweep(args) -> int:
    from .evaluate import sweep
    try:
        sweep(_resolve_scene(args.scene), steps=args.steps, progress=not args.quiet)
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0


def cmd_bench(args) -> int:
    from .bench import STAGES, run_bench
    stages = STAGES if args.stage == "all" else (args.stage,)
    muscles = [m.strip() for m in args.muscles.split(",") if m.strip()] if args.muscles else None
    try:
        if args.report:
            from .bench.report import write_report
            write_report(args.report, _resolve_scene(args.scene), quick=args.quick,
                         osim_model=args.osim, command=" ".join(["muscle-ros"] + sys.argv[1:]))
            return 0
        run_bench(_resolve_scene(args.scene), postures=args.postures, quick=args.quick,
                  stages=stages, muscles=muscles, motion=args.motion, baseline=args.baseline,
                  rounds=args.rounds, messages=args.messages)
    except SceneError as exc:
        print(exc, file=sys.stderr)
        return 1
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        print(f"muscle-ros bench: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_render(args) -> int:
    from .scene import Scene
    from .render import VIEWS, parse_pose, render
    try:
        pose = parse_pose(args.pose)
        scene = Scene.from_file(_resolve_scene(args.scene))
    except (SceneError, ValueError) as exc:
        print(f"muscle-ros render: {exc}", file=sys.stderr)
        return 1
    unknown = [n for n in pose if n not in scene.joint_names]
    if unknown:
        print(f"muscle-ros render: unknown joints {unknown}; the scene has "
              f"{', '.join(scene.joint_names)}", file=sys.stderr)
        return 1
    if args.view not in VIEWS:
        print(f"muscle-ros render: unknown view '{args.view}' ({', '.join(VIEWS)})",
              file=sys.stderr)
        return 1
    render(scene, pose, args.out, view=args.view, lines=args.lines, fields=args.fields,
           strain=args.strain, title=args.pose or "rest")
    print(f"wrote {args.out}")
    return 0


def cmd_import_osim(args) -> int:
    from .io.osim import import_osim_main
    return import_osim_main(args)


def cmd_node(args) -> int:
    from .ros.node import main as node_main
    argv = ["muscle_node"]
    if args.scene:
        argv += ["--ros-args", "-p", f"scene_file:={os.path.abspath(args.scene)}", "--"]
    return node_main(argv + args.ros_args)


def cmd_demo(args) -> int:
    from .ros.demo import demo_main
    return demo_main(args)


def cmd_replay(args) -> int:
    from .ros.replay import replay_main
    return replay_main(args)


def cmd_process(args) -> int:
    from .process import process_main
    return process_main(args)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if "--ros-args" in argv:                 # ROS arguments go to rclpy untouched
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    parser = argparse.ArgumentParser(
        prog="muscle-ros",
        description="Real-time muscle deformation from a joint stream (ROS 2 Jazzy).")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate and compile a scene file, update it at rest",
                       description="Validate a scene file, open the files it references, "
                                   "compile it and run one update at the rest posture; print "
                                   "a summary (exit 0) or every problem with its document "
                                   "path (exit 1).")
    _scene_arg(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("eval", help="run a motion CSV through the model, write per-muscle CSV",
                       description="MOTION.csv: optional 't' column (s, never decreasing) "
                                   f"and one column per joint ({UNITS_HELP}), one posture "
                                   "per row. OUT.csv: "
                                   "t,muscle,length,elongation_min,elongation_max,volume_ratio.")
    _scene_arg(p)
    p.add_argument("--motion", required=True, help="input motion CSV")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument("--mode", choices=SOLVER_MODES, default=None,
                   help="override the scene's solver mode")
    p.add_argument("--rate", type=float, default=30.0,
                   help="posture rate (Hz) when the motion has no 't' column (default 30)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("sweep", help="sweep every joint of the scene and print muscle lengths")
    _scene_arg(p)
    p.add_argument("--steps", type=int, default=21, help="postures per joint (default 21)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("bench", help="measure the cost of each stage of an update",
                       description="Print what each stage costs, labelled with the machine; "
                                   "comparisons are ratios measured in the same run.")
    _scene_arg(p)
    p.add_argument("--stage", default="all",
                   choices=("all", "lines", "mesh", "markers", "node", "two-process", "accuracy",
                            "process", "volumes", "soak", "lod"),
                   help="which measurements (default all; soak and lod only when named)")
    p.add_argument("--messages", type=int, default=1_000_000,
                   help="JointState messages of the soak stage (default 1000000)")
    p.add_argument("--postures", type=int, default=2000, help="postures to time (default 2000)")
    p.add_argument("--muscles", default=None,
                   help="comma-separated subset of the scene's muscles (lines, mesh stages)")
    p.add_argument("--motion", choices=("smooth", "elbow-sweep"), default="smooth",
                   help="smooth: every joint, slow sines (default); elbow-sweep: the elbow "
                        "0..130 deg and back in small steps")
    p.add_argument("--baseline", default=None, metavar="REV",
                   help="a git revision of this repository (or a checkout directory): time the "
                        "lines and mesh stages with it too, alternating, and print the ratio")
    p.add_argument("--rounds", type=int, default=5,
                   help="alternating rounds with --baseline (default 5)")
    p.add_argument("--quick", action="store_true", help="a short run (for smoke tests)")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="write the speed-against-error report (Markdown, PNG plots, JSON) "
                        "into DIR instead of printing the stages")
    p.add_argument("--osim", default=None, metavar="MODEL.osim",
                   help="with --report: the OpenSim model to compare against (needs opensim)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("render", help="draw the muscles at a posture into a PNG")
    _scene_arg(p)
    p.add_argument("--pose", default="", help=f"joint=value,... ({UNITS_HELP})")
    p.add_argument("--out", required=True, help="output PNG")
    p.add_argument("--view", default="front", help="front, side, back, top or iso")
    p.add_argument("--lines", action="store_true", help="also draw the action lines")
    p.add_argument("--fields", action="store_true", help="also draw the force fields")
    p.add_argument("--strain", action="store_true", help="colour the meshes by strain")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("import-osim", help="convert an OpenSim model (.osim) into a scene YAML")
    from .io.osim import add_arguments as add_osim_arguments
    add_osim_arguments(p)
    p.set_defaults(func=cmd_import_osim)

    p = sub.add_parser("demo", help="the main job: the node on the bundled arm, moving")
    from .ros.demo import add_arguments as add_demo_arguments
    add_demo_arguments(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("replay", help="publish a bag's JointState messages as ros2 bag play",
                       description="Publish the JointState messages of a rosbag2 bag (sqlite3 "
                                   "or MCAP) with their recorded timing; --clock publishes "
                                   "/clock for use_sim_time.")
    from .ros.replay import add_arguments as add_replay_arguments
    add_replay_arguments(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("process", help="run the model over every JointState of a bag, offline",
                       description="No ROS graph: every JointState of BAG through the model; "
                                   "OUT.mcap (rosbag2 MCAP) gets the input, the diagnostics "
                                   "and the markers; --export-meshes writes PLY per frame.")
    from .process import add_arguments as add_process_arguments
    add_process_arguments(p)
    p.set_defaults(func=cmd_process)

    from .mocap_commands import add_commands as add_mocap_commands
    add_mocap_commands(sub)             # bvh2bag, play-bvh, urdf

    p = sub.add_parser("node", help="run the ROS 2 node (muscle_node)")
    _scene_arg(p)
    p.set_defaults(func=cmd_node)

    args = parser.parse_args(argv)
    args.ros_args = ros_args
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
