"""Matplotlib figures written to files (the Agg backend: no display needed)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cdpr_drake.robot import CableRobot  # noqa: E402


def _save(fig, path: str) -> str:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def workspace_slices(result, robot: CableRobot, path: str) -> str:
    """Three slices through the grid centre (xy, xz, yz) of the capacity margin, workspace outlined."""
    xs, ys, zs = result.axes
    cx, cy, cz = (np.argmin(np.abs(a - c)) for a, c in zip(result.axes, robot.home_pose[:3], strict=True))
    margin = np.where(np.isfinite(result.capacity_margin), result.capacity_margin, np.nan)
    views = [
        ("x (m)", "y (m)", xs, ys, margin[:, :, cz], result.mask[:, :, cz], f"z = {zs[cz]:.3f} m"),
        ("x (m)", "z (m)", xs, zs, margin[:, cy, :], result.mask[:, cy, :], f"y = {ys[cy]:.3f} m"),
        ("y (m)", "z (m)", ys, zs, margin[cx, :, :], result.mask[cx, :, :], f"x = {xs[cx]:.3f} m"),
    ]
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.2))
    vmax = np.nanmax(np.abs(margin)) if np.isfinite(margin).any() else 1.0
    for ax, (lx, ly, a, b, m, mask, title) in zip(axs, views, strict=True):
        im = ax.pcolormesh(a, b, m.T, shading="nearest", cmap="RdYlGn", vmin=-vmax, vmax=vmax)
        if mask.any() and not mask.all():
            ax.contour(a, b, mask.T.astype(float), levels=[0.5], colors="k", linewidths=1.2)
        ax.set_xlabel(lx)
        ax.set_ylabel(ly)
        ax.set_title(f"{robot.name}: capacity margin, {title}")
        ax.set_aspect("equal")
    fig.colorbar(im, ax=axs, shrink=0.8, label="capacity margin (N; black line: workspace boundary)")
    return _save(fig, path)


def workspace_3d(result, robot: CableRobot, path: str, max_points: int = 6000) -> str:
    """A 3-D scatter of the workspace points coloured by capacity margin, with the anchors."""
    pts = result.points[result.mask.ravel()]
    margin = result.capacity_margin.ravel()[result.mask.ravel()]
    if pts.shape[0] > max_points:
        keep = np.random.default_rng(0).choice(pts.shape[0], max_points, replace=False)
        pts, margin = pts[keep], margin[keep]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if pts.size:
        sc = ax.scatter(*pts.T, c=margin, s=3, cmap="viridis", alpha=0.5)
        fig.colorbar(sc, ax=ax, shrink=0.6, label="capacity margin (N)")
    U = robot.frame_anchors
    ax.scatter(*U.T, c="r", s=30, marker="^", label="frame anchors U_i")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{robot.name}: workspace, {result.volume * 1e3:.2f} litres")
    ax.legend(loc="upper left")
    return _save(fig, path)


def time_series(
    t: np.ndarray,
    series: Sequence[tuple[np.ndarray, str, str]],
    ylabel: str,
    title: str,
    path: str,
    labels: Sequence[str] | None = None,
) -> str:
    """Lines over time. ``series`` holds (values (T, k), style, legend prefix) triples."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for values, style, prefix in series:
        values = np.atleast_2d(np.asarray(values).T).T
        for i in range(values.shape[1]):
            name = labels[i] if labels is not None and i < len(labels) else str(i)
            ax.plot(t, values[:, i], style, label=f"{prefix}{name}" if prefix or labels else None, lw=1.3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=2, loc="upper right" if t.size > 20000 else "best")
    return _save(fig, path)


def simulation_figures(log, robot: CableRobot, out_dir: str) -> list[str]:
    """The paper's Figure 10 (cable lengths) and 11 (platform XYZ, predicted vs actual), tensions, errors."""
    from cdpr_drake.kinematics import inverse_kinematics

    paths = []
    actual_lengths = inverse_kinematics(robot, log.actual_pose)
    fig, ax = plt.subplots(figsize=(9, 4.8))
    for i, name in enumerate(robot.cable_names):
        (line,) = ax.plot(log.t, log.planned_lengths[:, i], "-", lw=1.4, label=name)
        ax.plot(log.t, actual_lengths[:, i], ":", color=line.get_color(), lw=1.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cable length (m)")
    ax.set_title(f"{robot.name}: cable lengths, planned (solid) and simulated (dotted) (paper Fig. 10)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    paths.append(_save(fig, os.path.join(out_dir, "fig10_cable_lengths.png")))

    fig, ax = plt.subplots(figsize=(9, 4.8))
    for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)):
        ax.plot(log.t, log.planned_pose[:, k], "-", color=color, lw=1.4, label=f"{axis} predicted")
        ax.plot(log.t, log.actual_pose[:, k], "--", color=color, lw=1.8, label=f"{axis} actual")
        if log.t_estimate.size:
            ax.plot(log.t_estimate, log.estimated_pose[:, k], ".", color=color, ms=2, label=f"{axis} estimated (FK)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("platform position (m)")
    ax.set_title(f"{robot.name}: end-effector XYZ, predicted and actual (paper Fig. 11)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    paths.append(_save(fig, os.path.join(out_dir, "fig11_xyz_predicted_actual.png")))

    paths.append(
        time_series(
            log.t_tension,
            [(log.tensions, "-", "")],
            "tension (N)",
            f"{robot.name}: cable tensions (f_min {robot.f_min.min():g} N, f_max {robot.f_max.max():g} N)",
            os.path.join(out_dir, "tensions.png"),
            labels=robot.cable_names,
        )
    )
    error = 1e3 * np.linalg.norm(log.actual_pose[:, :3] - log.planned_pose[:, :3], axis=1)
    paths.append(
        time_series(
            log.t,
            [(error, "-", "")],
            "position error (mm)",
            f"{robot.name}: tracking error |p_actual - p_planned|",
            os.path.join(out_dir, "tracking_error.png"),
            labels=["error"],
        )
    )
    return paths


def workspace_meshcat(result, robot: CableRobot, meshcat, path: str = "/workspace") -> None:
    """The workspace points as a Meshcat point cloud coloured by capacity margin (viridis)."""
    from pydrake.perception import BaseField, Fields, PointCloud

    mask = result.mask.ravel()
    pts = result.points[mask]
    margin = result.capacity_margin.ravel()[mask]
    cloud = PointCloud(pts.shape[0], Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = pts.T
    scale = (margin - margin.min()) / max(float(np.ptp(margin)), 1e-12) if pts.size else margin
    cloud.mutable_rgbs()[:] = (255 * plt.get_cmap("viridis")(scale)[:, :3].T).astype(np.uint8)
    cell = min(a[1] - a[0] for a in result.axes if a.size > 1)
    meshcat.SetObject(path, cloud, point_size=0.6 * cell)


def build_figures(result, out_dir: str) -> list[str]:
    """Top views of every layer (planned footprints, laid bricks coloured by placement error) and the errors."""
    from matplotlib.collections import PolyCollection

    seq = result.sequence
    bricks = seq.bricks
    err_mm = 1e3 * result.position_errors
    yaw_deg = np.degrees(result.yaw_errors)
    layers = len(seq.courses)
    fig, axs = plt.subplots(1, layers, figsize=(6.5 * layers, 5), squeeze=False)
    vmax = max(float(np.nanmax(err_mm)) if np.isfinite(err_mm).any() else 0.0, 1e-3)
    for layer, ax in enumerate(axs[0]):
        idx = [k for k, b in enumerate(bricks) if b.layer == layer]
        planned = [bricks[k].footprint() for k in idx]
        ax.add_collection(PolyCollection(planned, facecolors="none", edgecolors="0.6", linewidths=0.8, linestyles=":"))
        laid = []
        for k in idx:
            b = bricks[k]
            if np.isfinite(result.placed_pose[k, 0]):
                moved = type(b)(
                    b.layer,
                    b.index,
                    b.wall,
                    b.segment,
                    result.placed_pose[k, :3],
                    result.placed_pose[k, 3],
                    b.length,
                    b.width,
                    b.height,
                )
                laid.append((moved.footprint(), err_mm[k]))
        if laid:
            pc = PolyCollection(
                [p for p, _ in laid],
                array=np.array([e for _, e in laid]),
                cmap="viridis",
                edgecolors="k",
                linewidths=0.4,
            )
            pc.set_clim(0, vmax)
            ax.add_collection(pc)
        cut = [bricks[k] for k in idx if bricks[k].length < seq.plan.brick.length - 1e-9]
        for b in cut:
            ax.text(*b.center[:2], "c", ha="center", va="center", fontsize=6, color="w")
        ax.plot(*seq.supply, "ks", ms=8, label="supply")
        ax.set_title(f"layer {layer + 1}: {len(idx)} bricks ({len(cut)} cut, 'c')")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.legend(loc="lower left", fontsize=7)
    if laid:
        fig.colorbar(pc, ax=axs[0].tolist(), shrink=0.8, label="placement error (mm)")
    fig.suptitle(f"{seq.plan.name}: laid bricks over the plan (dotted)")
    paths = [_save(fig, os.path.join(out_dir, "build_layers.png"))]

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    order = np.arange(len(bricks))
    colors = np.array([b.layer for b in bricks])
    a1.scatter(order, err_mm, c=colors, cmap="coolwarm", s=14)
    a1.axhline(1.0, color="r", lw=1, ls="--", label="target 1 mm")
    a1.set_ylabel("position error (mm)")
    a1.set_yscale("log")
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    a2.scatter(order, yaw_deg, c=colors, cmap="coolwarm", s=14)
    a2.axhline(1.0, color="r", lw=1, ls="--", label="target 1 deg")
    a2.set_ylabel("yaw error (deg)")
    a2.set_yscale("log")
    a2.set_xlabel("brick, in laying order (colour: layer)")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    a1.set_title(f"{seq.plan.name}: where each brick was laid, against the plan")
    paths.append(_save(fig, os.path.join(out_dir, "placement_errors.png")))
    return paths
