"""``muscle-ros process BAG --out OUT.mcap``: the model over every JointState of a bag, offline.

What it is for: results of a recording without a ROS graph (no rclpy, no
DDS), as fast as the model runs. Each JointState of the bag goes through what
the node does with it -- the same checks (:class:`~muscle_ros.ros.joint_input.JointInput`:
mismatched or empty messages dropped, non-finite values ignored, a zero stamp
takes the bag's receive time), one ``scene.update``, the same diagnostics
(:func:`~muscle_ros.ros.diagnostics.muscle_report`, statuses named
``muscle_node: <muscle>``) and the same Marker bytes
(:class:`~muscle_ros.ros.markers.MuscleMarkers`) -- and the output is a
rosbag2 MCAP file (:mod:`muscle_ros.io.mcap_bag`) holding:

=========================  ==================================  =========================
``/joint_states``          the input (the bag's topic name)   the recorded QoS
``/muscle_diagnostics``    DiagnosticArray, every update       reliable
``/muscle_markers``        Marker per muscle, ``marker_rate``  reliable
``/muscle_markers_array``  the last marker set, once           reliable, transient local
=========================  ==================================  =========================

Every output message has the log time of the JointState it comes from, so the
file plays in step with the input (``ros2 bag play OUT.mcap``, Foxglove).
Markers are thinned to ``marker_rate`` per second of bag time (a full marker
set of the bundled arm scene is 2.95 MB); 0 writes them for every message.
``export_meshes`` writes every frame's surfaces as PLY files
(:mod:`muscle_ros.io.mesh_export`), meshes then being computed for every message.

Deterministic: the output depends only on the bag, the scene and the options
(the same inputs give the same bytes). The MCAP file and the mesh folders are
written under temporary names and moved in place at the end; an error or an
interrupt leaves neither.
"""
from __future__ import annotations

import math
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass

__all__ = ["process_bag", "ProcessStats", "diagnostic_array_cdr", "add_arguments", "process_main",
           "NODE_NAME"]

#: The statuses are named as the node's, under its default name.
NODE_NAME = "muscle_node"
#: The node's default marker colour (``color`` parameter).
DEFAULT_COLOR = (0.80, 0.25, 0.25, 1.0)


@dataclass
class ProcessStats:
    """What one run did."""

    messages: int = 0          # JointState messages read
    updates: int = 0           # model updates (accepted messages)
    dropped: int = 0           # messages the node would drop (mismatch, empty, ...)
    bad_results: int = 0       # updates whose result was not finite (nothing written)
    no_scene_joint: int = 0    # accepted messages naming none of the scene's joints
    bag_joints: tuple = ()     # the joint names of the first such message
    scene_joints: tuple = ()
    marker_sets: int = 0       # marker sets written
    mesh_files: int = 0        # PLY files written
    seconds: float = 0.0       # wall time, from the first message to the files in place
    cpu_seconds: float = 0.0   # CPU time of this process over the same span (all threads)
    out_bytes: int = 0

    @property
    def rate(self) -> float:
        """JointState messages per second of wall time."""
        return self.messages / self.seconds if self.seconds > 0 else 0.0

    @property
    def cpu_rate(self) -> float:
        """JointState messages per second of CPU time (what a machine shared with
        other jobs changes less than the wall-time rate)."""
        return self.messages / self.cpu_seconds if self.cpu_seconds > 0 else 0.0


def diagnostic_array_cdr(reports, sec: int, nanosec: int, frame_id: str,
                         hardware_id: str) -> bytes:
    """CDR bytes of the ``diagnostic_msgs/DiagnosticArray`` the node publishes on
    ``muscle_diagnostics`` for ``reports`` (:class:`~muscle_ros.ros.diagnostics.MuscleReport`):
    one status per muscle named ``muscle_node: <muscle>``, written by the node's own
    encoder (:func:`~muscle_ros.ros.diagnostics.encode_diagnostic_array`), so the
    offline output and the live topic carry the same bytes."""
    from .ros.diagnostics import encode_diagnostic_array
    return encode_diagnostic_array(reports, NODE_NAME, hardware_id, sec, nanosec, frame_id)


class _MeshFolders:
    """``DIR/<muscle>/`` written in a temporary folder next to ``DIR``, moved in at the end."""

    def __init__(self, directory, muscles):
        self.dir = os.path.abspath(directory)
        os.makedirs(os.path.dirname(self.dir) or ".", exist_ok=True)
        self.tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(self.dir)}.",
                                    suffix=".partial", dir=os.path.dirname(self.dir))
        for m in muscles:
            os.mkdir(os.path.join(self.tmp, m))
        self.muscles = list(muscles)

    def commit(self) -> None:
        os.makedirs(self.dir, exist_ok=True)
        for m in self.muscles:
            dst = os.path.join(self.dir, m)
            if os.path.isdir(dst):
                shutil.rmtree(dst)            # the previous run's frames of this muscle
            os.replace(os.path.join(self.tmp, m), dst)
        shutil.rmtree(self.tmp, ignore_errors=True)

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


def process_bag(bag_path, out_path, scene_path=None, topic: str = "joint_states",
                marker_rate: float = 10.0, strain_colors: bool = False, export_meshes=None,
                frame_id: str | None = None, progress: bool = True, stream=None) -> ProcessStats:
    """Run the scene over every JointState of ``bag_path``; write ``out_path`` (MCAP).

    scene_path : scene YAML (default: the bundled arm scene). topic : the bag's
    JointState topic. marker_rate : marker sets per second of bag time (0: every
    message). strain_colors : per-vertex strain colours in the markers and
    meshes. export_meshes : a folder for per-frame PLY files, or None.
    frame_id : the outputs' frame (default the scene's). progress : a tqdm bar
    on ``stream`` (default stderr).

    Raises BagError (the bag), SceneError (the scene), ValueError (an option),
    OSError (writing); nothing is left at ``out_path`` or in ``export_meshes`` then.
    """
    from tqdm import tqdm

    from .io.bags import JointStateBag
    from .io.mcap_bag import (DIAGNOSTIC_ARRAY, JOINT_STATE, MARKER, MARKER_ARRAY,
                              QOS_LATCHED, QOS_SENSOR_DATA, BagWriter, qos)
    from .io.mesh_export import PlySequence, PlyWriter
    from .ros.diagnostics import VolumeRatios, muscle_report, result_is_finite
    from .ros.joint_input import JointInput
    from .ros.marker_codec import encode_marker_array
    from .ros.markers import MuscleMarkers
    from .scene import Scene, bundled_scene_path

    if not (math.isfinite(marker_rate) and marker_rate >= 0):
        raise ValueError(f"--marker-rate must be >= 0 Hz, got {marker_rate}")
    if not str(out_path).endswith(".mcap"):
        raise ValueError(f"--out must name a .mcap file, got {out_path}")
    stream = stream or sys.stderr
    scene_path = scene_path or bundled_scene_path()
    scene = Scene.from_file(scene_path)
    spec = scene.model.spec
    scene.set_options(strain_colors=bool(strain_colors))
    label = os.path.basename(os.fspath(scene_path))
    frame = frame_id or spec.frame_id
    markers = MuscleMarkers(spec.muscles, scene.muscle_names, frame, DEFAULT_COLOR,
                            strain_colors)
    joint_input = JointInput(scene.joint_names)
    volumes = VolumeRatios()
    period_ns = int(round(1e9 / marker_rate)) if marker_rate > 0 else 0
    st = ProcessStats(scene_joints=tuple(scene.joint_names))

    with JointStateBag(bag_path, topic) as bag:
        meshes_out = _MeshFolders(export_meshes, scene.muscle_names) if export_meshes else None
        plys = {m: PlySequence(meshes_out.tmp, m) for m in scene.muscle_names} if meshes_out \
            else {}
        # the files are written on a thread of their own (the system calls release
        # the GIL), while the next messages are computed
        writer = PlyWriter() if meshes_out else None
        try:
            with BagWriter(out_path, overwrite=True) as out:
                out.add_topic(bag.topic, JOINT_STATE,
                              bag.offered_qos[0] if bag.offered_qos else QOS_SENSOR_DATA)
                out.add_topic("/muscle_diagnostics", DIAGNOSTIC_ARRAY, qos(depth=10))
                out.add_topic("/muscle_markers", MARKER, qos(depth=20))
                out.add_topic("/muscle_markers_array", MARKER_ARRAY, QOS_LATCHED)
                last_marker_t, last_blobs, last_log = None, None, None
                bar = tqdm(total=bag.count, unit="msg", disable=not progress, file=stream,
                           desc=os.path.basename(os.fspath(bag_path)), mininterval=0.5)
                t_begin, cpu_begin = time.perf_counter(), time.process_time()
                for t_ns, data in bag.messages():
                    st.messages += 1
                    bar.update(1)
                    out.write(bag.topic, t_ns, data)
                    sec, nsec, names, positions = bag.decode(data)
                    sample = joint_input.convert(names, positions, (sec, nsec), t_ns * 1e-9)
                    if not sample.accepted:
                        st.dropped += 1
                        continue
                    if not sample.positions and not sample.non_finite:
                        st.no_scene_joint += 1          # the update holds the last posture
                        st.bag_joints = st.bag_joints or tuple(names[:8])
                    # the marker gate in integer ns: float seconds of an epoch stamp
                    # resolve only ~0.2 us, enough to miss a period by a hair
                    t_gate = sec * 1_000_000_000 + nsec if sample.stamped else t_ns
                    if sample.time_reset:
                        last_marker_t = None
                    due = (period_ns == 0 or last_marker_t is None or t_gate < last_marker_t
                           or t_gate - last_marker_t >= period_ns)
                    result = scene.update(sample.positions, sample.t,
                                          meshes=due or bool(meshes_out))
                    if result.posture_rejected or not result_is_finite(result):
                        st.bad_results += 1
                        continue
                    if due or meshes_out:
                        volumes.record(result, (sec, nsec))
                    reports = [muscle_report(r, *markers.ranges[r.name], volumes.get(r.name))
                               for r in result]
                    out.write("/muscle_diagnostics", t_ns,
                              diagnostic_array_cdr(reports, sec, nsec, frame, label))
                    if due:
                        blobs = [markers.delete_all(sec, nsec)] + markers.encode(result, sec,
                                                                                  nsec)
                        # the first set clears what a previous run left in a viewer
                        for b in blobs if last_blobs is None else blobs[1:]:
                            out.write("/muscle_markers", t_ns, b)
                        last_blobs, last_log, last_marker_t = blobs, t_ns, t_gate
                        st.marker_sets += 1
                    if meshes_out:
                        batch = []
                        for r in result:
                            v, c, tri = markers.geometry(r)
                            batch.append(plys[r.name].encode(st.updates, v, tri, c))
                        writer.submit(batch)
                        st.mesh_files += len(batch)
                    st.updates += 1
                if last_blobs is not None:
                    out.write("/muscle_markers_array", last_log, encode_marker_array(last_blobs))
                bar.close()
                if writer:
                    writer.close()             # every file written, or its error raised
            if meshes_out:
                meshes_out.commit()
            st.seconds = time.perf_counter() - t_begin     # finishing and moving included
            st.cpu_seconds = time.process_time() - cpu_begin
        except BaseException:
            if writer:
                writer.abort()                 # before the folder goes
            if meshes_out:
                meshes_out.abort()
            raise
    st.out_bytes = os.path.getsize(out_path)
    return st


# ----------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------
def add_arguments(p) -> None:
    """The options of ``muscle-ros process``."""
    p.add_argument("bag", help="rosbag2 directory (metadata.yaml + .db3 or .mcap), or a "
                               ".mcap / .db3 file")
    p.add_argument("--out", required=True, help="output MCAP file (rosbag2 format)")
    p.add_argument("--scene", default=None,
                   help="scene YAML file (default: the bundled arm scene)")
    p.add_argument("--topic", default="joint_states",
                   help="JointState topic of the bag (default joint_states)")
    p.add_argument("--marker-rate", type=float, default=10.0,
                   help="marker sets written per second of bag time (default 10; 0: every "
                        "message)")
    p.add_argument("--strain-colors", action="store_true",
                   help="per-vertex strain colours in the markers and meshes")
    p.add_argument("--frame-id", default=None, help="frame of the outputs (default: the "
                                                    "scene's frame_id)")
    p.add_argument("--export-meshes", default=None, metavar="DIR",
                   help="write every frame's muscle surfaces to DIR/<muscle>/<muscle>_NNNNNN.ply")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class _Terminated(BaseException):
    """SIGTERM: unwinds like Ctrl-C, so the temporary files are removed. A BaseException,
    as KeyboardInterrupt is: raised wherever the signal lands, it must not be taken for
    a bad message by an ``except Exception`` on the way out."""


def process_main(args) -> int:
    """``muscle-ros process`` from parsed ``args``: exit 0, or 1 with one line on stderr."""
    from .io.bags import BagError
    from .model.errors import SceneError

    def on_term(signum, frame):
        raise _Terminated()
    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        st = process_bag(args.bag, args.out, scene_path=args.scene, topic=args.topic,
                         marker_rate=args.marker_rate, strain_colors=args.strain_colors,
                         export_meshes=args.export_meshes, frame_id=args.frame_id,
                         progress=not args.quiet)
    except (BagError, SceneError) as exc:
        print(f"muscle-ros process: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as exc:
        print(f"muscle-ros process: {exc}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, _Terminated):
        print(f"muscle-ros process: interrupted; {args.out} not written", file=sys.stderr)
        return 130
    except SystemError as exc:
        # a signal that lands while compiled (numba) code is calling back into Python
        # comes out as a SystemError whose cause is the KeyboardInterrupt or _Terminated
        if not isinstance(exc.__cause__, (KeyboardInterrupt, _Terminated)):
            raise
        print(f"muscle-ros process: interrupted; {args.out} not written", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if st.no_scene_joint:
        print(f"muscle-ros process: warning: {st.no_scene_joint} of {st.updates} JointState "
              f"messages name none of the scene's joints (the bag has "
              f"{', '.join(st.bag_joints)}; the scene drives "
              f"{', '.join(st.scene_joints)})", file=sys.stderr)
    extra = f", {st.mesh_files} PLY files in {args.export_meshes}" if args.export_meshes else ""
    print(f"processed {st.messages} JointState messages in {st.seconds:.2f} s "
          f"({st.rate:.0f} messages/s; {st.cpu_rate:.0f} per s of CPU): {st.updates} updates, {st.dropped} dropped, "
          f"{st.bad_results} not finite; wrote {args.out} ({st.out_bytes / 1e6:.1f} MB, "
          f"{st.marker_sets} marker sets){extra}")
    return 0
