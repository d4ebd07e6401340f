"""``muscle-ros render``: a PNG of the scene at a posture (matplotlib, no display needed).

Draws the bones as sticks (from the update's bone transforms), the muscle meshes
(shaded by a fixed light; one colour per muscle, or the core's strain colours with
a colour bar), and optionally the action lines and the force fields.
"""
from __future__ import annotations

import numpy as np

VIEWS = {"front": (0.0, 0.0), "side": (0.0, -90.0), "back": (0.0, 180.0),
         "top": (90.0, -90.0), "iso": (20.0, -60.0)}
PALETTE = ["#c0392b", "#e67e22", "#8e44ad", "#2980b9", "#16a085", "#27ae60", "#f1c40f",
           "#d35400", "#e84393", "#7f8c8d", "#2c3e50", "#00b894"]


def parse_pose(text: str | None) -> dict:
    """``name=value,name=value`` -> dict; values as :func:`muscle_ros.io.units.parse_joint_value`
    reads them (radians or metres; ``deg`` suffix for degrees)."""
    from .io.units import parse_joint_value
    out = {}
    if not text:
        return out
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise ValueError(f"pose item '{item}': expected name=value")
        name, value = item.split("=", 1)
        try:
            out[name.strip()] = parse_joint_value(value)
        except ValueError as exc:
            raise ValueError(f"pose item '{item}': {exc}") from None
    return out


def _ellipsoid_wire(rot, centre, radii, n=16):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    p = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1) * radii
    return p @ rot.T + centre


def _strain_colormap():
    """The core's strain colour map (:func:`muscle_ros.model.mesh.strain_colors`) on
    [-1, 1]: -1 shortened to the muscle's range limit, 0 rest length, +1 lengthened
    to its limit."""
    from matplotlib.colors import ListedColormap

    from .model.mesh import strain_colors
    return ListedColormap(strain_colors(np.linspace(0.0, 2.0, 256), 1.0)[:, :3], name="strain")


def render(scene, positions: dict, out_path: str, view: str = "front", lines: bool = True,
           fields: bool = False, strain: bool = False,
           size=(6.0, 8.0), dpi=110, title: str | None = None, ax=None,
           bones_drawn: bool = True):
    """Update ``scene`` to ``positions`` and draw it into ``out_path`` (PNG).

    ``strain``: colour the meshes by the core's strain colours (white at rest length,
    blue shortened, red lengthened, full colour at the muscle's ``range`` limits),
    with a colour bar as the legend; otherwise one palette colour per muscle, named
    in the legend. Bones are drawn from the update's bone transforms
    (``result.bones``): the bones a muscle or field rides on, and their ancestors.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    was = scene.options.strain_colors
    if strain != was:
        scene.set_options(strain_colors=strain)
    try:
        result = scene.update(positions)
    finally:
        if strain != was:
            scene.set_options(strain_colors=was)
    model = scene.model
    own = ax is None
    if own:
        fig = plt.figure(figsize=size, dpi=dpi)
        ax = fig.add_subplot(projection="3d")
    bones = result.bones
    if bones_drawn and bones is not None:
        sk = model.skeleton
        for p, c in zip(sk.joint_parent, sk.joint_child):
            seg = bones[[p, c], :3, 3]
            if np.linalg.norm(seg[1] - seg[0]) > 1e-6:
                ax.plot(*seg.T, "-", color="0.6", lw=3.0, alpha=0.8)
    light = np.array([0.4, -0.6, 0.7])
    light /= np.linalg.norm(light)
    pts = []
    legend = []
    coloured = False
    for i, m in enumerate(result):
        if m.vertices is not None and m.triangles is not None and len(m.triangles):
            tri = m.vertices[m.triangles]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            nn = np.linalg.norm(normal, axis=1, keepdims=True)
            normal = normal / np.maximum(nn, 1e-300)
            shade = 0.35 + 0.65 * np.clip(normal @ light, 0.0, 1.0)
            if strain and m.colors is not None:
                base = m.colors[m.triangles].mean(axis=1)[:, :3]
                coloured = True
            else:
                base = np.tile(matplotlib.colors.to_rgb(PALETTE[i % len(PALETTE)]), (len(tri), 1))
            col = np.clip(base * shade[:, None], 0, 1)
            ax.add_collection3d(Poly3DCollection(tri, facecolors=col, edgecolors="none"))
            pts.append(m.vertices)
            legend.append(matplotlib.patches.Patch(color=PALETTE[i % len(PALETTE)],
                                                   label=m.name))
        if lines or m.vertices is None:
            ax.plot(*m.nodes.T, "-o", color="k", lw=1.0, ms=2.0)
            pts.append(m.nodes)
    if fields and model.lines.fields.n and bones is not None:
        from .model import fields as fieldmod
        rot, centre = fieldmod.pose_fields(model.lines.fields, bones)
        fs = model.lines.fields
        for f in range(fs.n):
            r = fs.surface[f]          # the geometry as given (a surface wrap's surface)
            radii = r if fs.shape[f] != fieldmod.CAPSULE else np.array([r[0], r[0], r[2] + r[0]])
            w = _ellipsoid_wire(rot[f], centre[f], radii)
            ax.plot_wireframe(w[..., 0], w[..., 1], w[..., 2], color="tab:blue" if fs.repel[f]
                              else "tab:green", lw=0.3, alpha=0.5)
    allp = np.concatenate(pts) if pts else np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    mid, half = (lo + hi) / 2, max((hi - lo).max() / 2, 1e-3) * 1.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.6)
    elev, azim = VIEWS.get(view, VIEWS["front"])
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()
    if title:
        ax.set_title(title.replace(",", ", "), fontsize=8, wrap=True)
    if coloured:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        bar = ax.figure.colorbar(ScalarMappable(Normalize(-1.0, 1.0), _strain_colormap()),
                                 ax=ax, orientation="horizontal", shrink=0.6, pad=0.02,
                                 ticks=[-1.0, 0.0, 1.0])
        bar.ax.set_xticklabels(["shortened\n(range limit)", "rest length",
                                "lengthened\n(range limit)"], fontsize=7)
        bar.set_label("strain of each muscle, relative to its range", fontsize=7)
    elif legend:
        ax.legend(handles=legend, loc="lower left", fontsize=7, frameon=False)
    if own:
        fig.tight_layout()
        fig.savefig(out_path)
        plt.close(fig)
    return result
