"""Figures of a verification (matplotlib; no I/O: callers save them).

Colours are the Okabe–Ito colour-blind-safe palette: held = bluish green, squeezed = blue (the other
pass: still pressed by the soft parts), displaced = yellow, escaped = vermillion, unstable = black."""

from __future__ import annotations


import numpy as np

STATUS_COLOURS = {"held": "#009E73", "squeezed": "#0072B2", "displaced": "#F0E442", "escaped": "#D55E00",
                  "unstable": "#000000"}
_DARK = ("squeezed", "escaped", "unstable")           # statuses whose cells get white text


def outcomes(rows: list[dict], labels: list[str] | None = None, title: str | None = None):
    """Grid of outcomes: one row per candidate, one column per test × direction (the direction's
    angle in degrees in 2D, its axis or index in 3D, hand frame), cells coloured by status and annotated with the maximum
    displacement (mm). ``labels``: one per candidate (e.g. its width)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from .protocol import direction_label

    cols = list(dict.fromkeys((r["test"], r["direction"]) for r in rows))
    n = 1 + max(r["candidate"] for r in rows)
    code = np.zeros((n, len(cols)))
    disp = np.full((n, len(cols)), np.nan)
    names = list(STATUS_COLOURS)
    where = {}
    for r in rows:
        j = cols.index((r["test"], r["direction"]))
        code[r["candidate"], j] = names.index(r["status"])
        disp[r["candidate"], j] = r["max_displacement"]
        where[j] = direction_label(r)
    fig, ax = plt.subplots(figsize=(max(6, 0.45 * len(cols) + 2), max(2.5, 0.35 * n + 1.5)))
    ax.imshow(code, cmap=ListedColormap(list(STATUS_COLOURS.values())), vmin=0, vmax=len(names) - 1, aspect="auto")
    for i in range(n):
        for j in range(len(cols)):
            if np.isfinite(disp[i, j]) and n * len(cols) <= 600:
                txt = f"{disp[i, j] * 1e3:.0f}" if disp[i, j] < 1 else ">1 m"
                ax.text(j, i, txt, ha="center", va="center", fontsize=6,
                        color="white" if names[int(code[i, j])] in _DARK else "black")
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([f"{t}\n{where[j]}" for j, (t, _) in enumerate(cols)], fontsize=6)
    ax.set_yticks(range(n))
    ax.set_yticklabels(labels if labels is not None else [str(i) for i in range(n)], fontsize=7)
    ax.set_xlabel("test, direction (hand frame); cell text: max displacement (mm)")
    ax.set_ylabel("candidate")
    ax.legend(handles=[Patch(color=c, label=s) for s, c in STATUS_COLOURS.items()],
              loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax.set_title(title or "physical outcome per candidate × test × direction")
    fig.tight_layout()
    return fig


def simulate_trajectory(scene, spec, test: str = "drop", direction: int = 0, frames: int = 6):
    """Classic-MuJoCo rollout of one environment of ``scene`` (2D or 3D); returns ``(times[frames] s,
    qpos[frames, nq], model, info)`` at evenly spaced times over the whole protocol (close + test)."""
    import mujoco
    from . import protocol
    from .verify import build

    xml, info = build(scene, spec)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    env, rows = protocol.environments([info], (test,), spec)
    k = [i for i, r in enumerate(rows) if r["direction"] == direction][0]
    e = {key: v[k:k + 1] for key, v in env.items()}
    d.qpos[:] = e["qpos0"][0]
    n = int(round(e["t_end"][0] / spec.dt))
    keep = set(np.linspace(0, n, frames).round().astype(int).tolist())
    times, qs = [], []
    for i in range(n + 1):
        if i in keep:
            times.append(d.time)
            qs.append(d.qpos.copy())
        if i == n:
            break
        inp = protocol.inputs(np.array([d.time]), e, spec, np)
        d.ctrl[:] = inp["ctrl"][0]
        d.xfrc_applied[:] = 0
        d.xfrc_applied[info["object_body_id"], :inp["force"].shape[1]] = inp["force"][0]
        if "mocap_pos" in inp:                  # 3D: the mocap target of the hand base
            d.mocap_pos[0], d.mocap_quat[0] = inp["mocap_pos"][0], inp["mocap_quat"][0]
        mujoco.mj_step(m, d)
    return np.array(times), np.array(qs), m, info


def filmstrip(scene, spec, test: str = "drop", direction: int = 0, frames: int = 6, title: str | None = None):
    """A row of frames of one environment, drawn with matplotlib from the MJCF's geoms (boxes,
    capsules seen end-on as discs, convex meshes) at the simulated body poses: object in orange,
    rigid hand parts grey, soft parts blue. Axes in mm, world frame; each frame is centred on the hand.
    Planar scenes only (it draws the xy projection, capsules end-on); a 3D scene's states are
    :func:`simulate_trajectory`'s."""
    import matplotlib.pyplot as plt
    import mujoco
    from matplotlib.patches import Circle, Polygon as MplPolygon

    if getattr(scene, "dimension", 2) == 3:
        raise ValueError(f"filmstrip: scene {scene.name!r} is 3D; it draws planar scenes only "
                         "(simulate_trajectory gives a 3D scene's states)")
    times, qs, m, info = simulate_trajectory(scene, spec, test, direction, frames)
    d = mujoco.MjData(m)
    fig, axes = plt.subplots(1, len(times), figsize=(2.2 * len(times), 2.6), squeeze=False)
    soft = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in info["soft_geoms"]}
    reg = info["region"]
    span = float(np.max(reg[1] - reg[0]))
    for ax, t, q in zip(axes[0], times, qs):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        for g in range(m.ngeom):
            body = m.geom_bodyid[g]
            colour = "#E69F00" if body == info["object_body_id"] else ("#56B4E9" if g in soft else "#555555")
            alpha = 0.6 if g in soft else 1.0
            pos, mat = d.geom_xpos[g][:2] * 1e3, d.geom_xmat[g].reshape(3, 3)[:2, :2]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                hx, hy = m.geom_size[g][:2] * 1e3
                corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ mat.T + pos
                ax.add_patch(MplPolygon(corners, color=colour, alpha=alpha, lw=0))
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                ax.add_patch(Circle(pos, m.geom_size[g][0] * 1e3, color=colour, alpha=alpha, lw=0))
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = m.geom_dataid[g]
                v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
                # mesh vertices live in the mesh's inertial frame: place them with the full 3D pose
                w = (v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])[:, :2] * 1e3
                w = np.unique(np.round(w, 6), axis=0)
                ang = np.arctan2(w[:, 1] - w[:, 1].mean(), w[:, 0] - w[:, 0].mean())
                ax.add_patch(MplPolygon(w[np.argsort(ang)], color=colour, alpha=alpha, lw=0))
        anchors = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in info["anchor_bodies"]]
        shift = (d.xpos[anchors, :2] - info["anchor_closed"]).mean(0)      # follow the hand
        c = ((reg[0] + reg[1]) / 2 + shift) * 1e3
        h = 0.75 * span * 1e3
        ax.set_xlim(c[0] - h, c[0] + h)
        ax.set_ylim(c[1] - h, c[1] + h)
        ax.set_aspect("equal")
        ax.set_title(f"t = {t:.2f} s", fontsize=8)
        ax.tick_params(labelsize=6)
    axes[0][0].set_ylabel("y (mm)")
    for ax in axes[0]:
        ax.set_xlabel("x (mm)", fontsize=7)
    fig.suptitle(title or f"{scene.name}: {test}, direction {direction}", fontsize=9)
    fig.tight_layout()
    return fig
