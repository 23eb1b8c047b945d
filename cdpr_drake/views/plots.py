"""Matplotlib figures written to files (the Agg backend: no display needed)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection
from matplotlib.ticker import MaxNLocator

from cdpr_drake.common.files import file_mode  # noqa: E402
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.model.robot import CableRobot  # noqa: E402


def save_figure(fig, path: str) -> str:
    """Saves through a uniquely named temporary file and a rename: two writers never share a name."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def segment_reduce(t: np.ndarray, values: np.ndarray, edges: np.ndarray, how: str = "max") -> np.ndarray:
    """Per segment [edges[k], edges[k+1]) the max, min or RMS over time of ``values`` (T, k) -> (K, k).

    A segment without samples gets NaN.
    """
    values = np.atleast_2d(np.asarray(values, float).T).T
    idx = np.searchsorted(t, edges[:-1], side="left")
    end = np.searchsorted(t, edges[1:], side="left")
    out = np.full((len(idx), values.shape[1]), np.nan)
    full = end > idx
    if not full.any():
        return out
    starts = idx[full]
    if how == "rms":
        csum = np.vstack([np.zeros(values.shape[1]), np.cumsum(values**2, axis=0)])
        out[full] = np.sqrt((csum[end[full]] - csum[starts]) / (end[full] - starts)[:, None])
        return out
    reduce = np.max if how == "max" else np.min
    for k in np.flatnonzero(full):
        out[k] = reduce(values[idx[k] : end[k]], axis=0)
    return out


def workspace_slice_cell(result, home_pose: np.ndarray) -> tuple[int, int, int]:
    """The grid cell (i, j, k) the slices cross at: the workspace's cell nearest the centroid of its
    cells, or the cell nearest ``home_pose`` (6,) when the workspace is empty."""
    if result.mask.any():
        inside = np.argwhere(result.mask)
        i, j, k = inside[np.argmin(np.sum((inside - inside.mean(axis=0)) ** 2, axis=1))]
        return int(i), int(j), int(k)
    i, j, k = (int(np.argmin(np.abs(a - c))) for a, c in zip(result.axes, home_pose[:3], strict=True))
    return i, j, k


def workspace_slices(result, robot: CableRobot, path: str) -> str:
    """Three slices (xy, xz, yz) of the capacity margin through the workspace's centre, workspace outlined.

    The slices cross at the grid cell nearest the centroid of the workspace's points (the home pose when
    the workspace is empty), so a workspace away from the frame's middle is not cut beside.
    """
    xs, ys, zs = result.axes
    cx, cy, cz = workspace_slice_cell(result, robot.home_pose)
    where = "through the workspace's centre" if result.mask.any() else "through the home pose (the workspace is empty)"
    margin = np.where(np.isfinite(result.capacity_margin), result.capacity_margin, np.nan)
    views = [
        ("x (m)", "y (m)", xs, ys, margin[:, :, cz], result.mask[:, :, cz], f"z = {zs[cz]:.3f} m"),
        ("x (m)", "z (m)", xs, zs, margin[:, cy, :], result.mask[:, cy, :], f"y = {ys[cy]:.3f} m"),
        ("y (m)", "z (m)", ys, zs, margin[cx, :, :], result.mask[cx, :, :], f"x = {xs[cx]:.3f} m"),
    ]
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.8), layout="constrained")
    vmax = np.nanmax(np.abs(margin)) if np.isfinite(margin).any() else 1.0
    for ax, (lx, ly, a, b, m, mask, title) in zip(axs, views, strict=True):
        im = ax.pcolormesh(a, b, m.T, shading="nearest", cmap="RdYlGn", vmin=-vmax, vmax=vmax)
        if mask.any() and not mask.all():
            ax.contour(a, b, mask.T.astype(float), levels=[0.5], colors="k", linewidths=1.2)
        ax.set_xlabel(lx)
        ax.set_ylabel(ly)
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.yaxis.set_major_locator(MaxNLocator(6))
    fig.suptitle(f"{robot.name}: capacity margin in slices {where}; black line: the workspace's boundary")
    fig.colorbar(im, ax=axs, shrink=0.8, label="capacity margin (N)")
    return save_figure(fig, path)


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
    return save_figure(fig, path)


def time_series(
    t: np.ndarray,
    series: Sequence[tuple[np.ndarray, str, str]],
    ylabel: str,
    title: str,
    path: str,
    labels: Sequence[str] | None = None,
    limits: Sequence[tuple[float, str]] = (),
    markers: tuple[np.ndarray, str] | None = None,
) -> str:
    """Lines over time. ``series`` holds (values (T, k), style, legend prefix) triples; ``limits``
    (value, label) pairs are drawn as dashed horizontal lines; ``markers`` (sample indices (K,), label) marks
    those samples of the first series (the waypoints on a path) with circles in each line's colour."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for s, (values, style, prefix) in enumerate(series):
        values = np.atleast_2d(np.asarray(values).T).T
        for i in range(values.shape[1]):
            name = labels[i] if labels is not None and i < len(labels) else str(i)
            (line,) = ax.plot(t, values[:, i], style, label=f"{prefix}{name}" if prefix or labels else None, lw=1.3)
            if markers is not None and s == 0:
                index = np.asarray(markers[0], int)
                ax.plot(t[index], values[index, i], "o", color=line.get_color(), ms=5,
                        label=markers[1] if i == 0 else None)  # fmt: skip
    for value, label in limits:
        ax.axhline(value, color="k", ls="--", lw=1.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=2, loc="upper right" if t.size > 20000 else "best")
    return save_figure(fig, path)


def timing_figure(timing, path: str, title: str, hand_duration: float | None = None) -> str:
    """A timed path's speed (m/s) and acceleration along it, each grid interval coloured by the constraint
    that bounds it (:class:`cdpr_drake.planning.timing.Timing`, before its smoothing); with
    ``hand_duration`` (s), the quintic hand timing of the same straight path for comparison."""
    _, dq, _, _ = timing.path.sample(timing.s)
    rate = np.linalg.norm(dq[:, :3], axis=1)  # m per unit s
    distance = np.r_[0.0, np.cumsum((rate[:-1] + rate[1:]) / 2 * np.diff(timing.s))]
    speed = rate * timing.s_dot
    accel = np.diff(speed**2) / (2 * np.maximum(np.diff(distance), 1e-300))
    names = [name.split(" (")[0] for name in timing.limiting]
    kinds = list(dict.fromkeys(names))
    colors = {k: plt.cm.tab10(i % 10) for i, k in enumerate(kinds)}
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, height_ratios=[2, 1])
    for k in range(len(names)):
        kw = dict(color=colors[names[k]], lw=2.2)
        ax.plot(distance[k : k + 2], speed[k : k + 2], **kw)
        ax2.plot(distance[k : k + 2], [accel[k], accel[k]], **kw)
    for name in kinds:
        ax.plot([], [], color=colors[name], lw=2.2, label=f"optimal, bounded by {name}")
    if hand_duration is not None:
        tau = np.linspace(0.0, 1.0, 400)
        d = distance[-1]
        along, rate = d * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), d * (30 * tau**2 - 60 * tau**3 + 30 * tau**4)
        ax.plot(along, rate / hand_duration, "k--", lw=1.2, label=f"by hand (quintic, {hand_duration:.2f} s)")
    ax.set_ylabel("platform speed (m/s)")
    ax.set_title(f"{title}: {timing.duration:.2f} s optimal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    ax2.set_xlabel("distance along the path (m)")
    ax2.set_ylabel("acceleration (m/s^2)")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def tension_figure(log, robot: CableRobot, path: str) -> str:
    """The cable tensions over time with the f_min line, and the f_max line when the tensions come within
    half of it (else the title gives f_max: drawn, it would flatten every line at the bottom)."""
    f_min, f_max = float(robot.f_min.min()), float(robot.f_max.max())
    finite = log.tensions[np.isfinite(log.tensions)]
    peak = float(finite.max()) if finite.size else 0.0
    limits = [(f_min, f"f_min {f_min:g} N")]
    title = f"{robot.name}: cable tensions"
    if peak >= 0.5 * f_max:
        limits.append((f_max, f"f_max {f_max:g} N"))
    else:
        title += f" (f_max {f_max:g} N, above the plot)"
    return time_series(log.t_tension, [(log.tensions, "-", "")], "tension (N)", title, path,
                       labels=robot.cable_names, limits=limits)  # fmt: skip


def simulation_figures(
    log, robot: CableRobot, out_dir: str, segments: np.ndarray | None = None, part_name: str = "part"
) -> list[str]:
    """The paper's Figure 10 (cable lengths) and 11 (platform XYZ, predicted vs actual), tensions, errors.

    ``segments``: for a long run made of many moves (a build), the times
    (K + 1,) that cut it into K parts (one per brick, say): the figures then
    show, per part, the worst of each quantity (tension band, largest errors)
    and the first part in full, instead of a wall of lines.
    """
    if segments is not None and len(segments) > 2:
        return _segmented_figures(log, robot, out_dir, np.asarray(segments, float), part_name)

    paths = []
    actual_lengths = inverse_kinematics(robot, log.actual_pose)
    fig, ax = plt.subplots(figsize=(9, 4.8))
    _lengths(ax, log, actual_lengths, robot, slice(None))
    ax.set_title(f"{robot.name}: cable lengths, planned (solid) and simulated (dotted) (paper Fig. 10)")
    ax.legend(fontsize=7, ncol=4)
    paths.append(save_figure(fig, os.path.join(out_dir, "fig10_cable_lengths.png")))

    fig, ax = plt.subplots(figsize=(9, 4.8))
    _xyz(ax, log, slice(None))
    ax.set_title(f"{robot.name}: end-effector XYZ, predicted and actual (paper Fig. 11)")
    paths.append(save_figure(fig, os.path.join(out_dir, "fig11_xyz_predicted_actual.png")))

    paths.append(tension_figure(log, robot, os.path.join(out_dir, "tensions.png")))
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


def overlapping_curves(values: np.ndarray, tolerance: float) -> list[list[int]]:
    """The columns of ``values`` (T, n) grouped by curves that coincide within ``tolerance`` at every sample
    (a symmetric robot's cables), in column order: one group per visible curve."""
    groups: list[list[int]] = []
    for i in range(values.shape[1]):
        for group in groups:
            if np.max(np.abs(values[:, i] - values[:, group[0]]), initial=0.0) <= tolerance:
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def _lengths(ax, log, actual_lengths: np.ndarray, robot: CableRobot, part: slice) -> None:
    """Planned (solid) and simulated (dotted) cable lengths over the samples ``part`` of the log. Cables
    whose planned curves coincide (to a micrometre) share one line and one legend entry ("a = b"), so
    the legend's entries are the curves seen."""
    planned = log.planned_lengths[part]
    for group in overlapping_curves(planned, 1e-6):
        name = " = ".join(robot.cable_names[i] for i in group)
        (line,) = ax.plot(log.t[part], planned[:, group[0]], "-", lw=1.4, label=name)
        for i in group:
            ax.plot(log.t[part], actual_lengths[part, i], ":", color=line.get_color(), lw=1.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cable length (m)")
    ax.grid(alpha=0.3)


def _xyz(ax, log, part: slice) -> None:
    """Planned, simulated and estimated x, y, z over the samples ``part`` of the log."""
    t = log.t[part]
    for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)):
        ax.plot(t, log.planned_pose[part, k], "-", color=color, lw=1.4, label=f"{axis} predicted")
        ax.plot(t, log.actual_pose[part, k], "--", color=color, lw=1.8, label=f"{axis} actual")
        if log.t_estimate.size:
            keep = (log.t_estimate >= t[0]) & (log.t_estimate <= t[-1])
            ax.plot(
                log.t_estimate[keep],
                log.estimated_pose[keep, k],
                ".",
                color=color,
                ms=2,
                label=f"{axis} estimated (FK)",
            )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("platform position (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)


def _segmented_figures(log, robot: CableRobot, out_dir: str, edges: np.ndarray, part_name: str) -> list[str]:
    """:func:`simulation_figures` of a long run: per part the worst values, and the first part in full."""

    paths = []
    part = np.arange(len(edges) - 1) + 1
    first = slice(0, max(int(np.searchsorted(log.t, edges[1])), 2))
    mm = 1e3
    actual_lengths = inverse_kinematics(robot, log.actual_pose)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7.5), layout="constrained")
    _lengths(a1, log, actual_lengths, robot, first)
    a1.set_title(f"{robot.name}: {part_name} 1 in full, planned (solid) and simulated (dotted) (paper Fig. 10)")
    a1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    worst = segment_reduce(log.t, mm * np.abs(actual_lengths - log.planned_lengths), edges, "max")
    for i, name in enumerate(robot.cable_names):
        a2.plot(part, worst[:, i], ".-", lw=0.8, ms=3, label=name)
    a2.set_xlabel(f"{part_name} (of {len(part)})")
    a2.set_ylabel("max |l_sim - l_plan| (mm)")
    a2.set_title(f"the worst cable-length error of each {part_name}")
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    a2.grid(alpha=0.3)
    paths.append(save_figure(fig, os.path.join(out_dir, "fig10_cable_lengths.png")))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7.5), layout="constrained")
    _xyz(a1, log, first)
    a1.set_title(f"{robot.name}: {part_name} 1 in full, end-effector XYZ predicted and actual (paper Fig. 11)")
    err = segment_reduce(log.t, mm * np.abs(log.actual_pose[:, :3] - log.planned_pose[:, :3]), edges, "max")
    for k, (axis, color) in enumerate(zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)):
        a2.plot(part, err[:, k], ".-", color=color, lw=0.8, ms=3, label=f"|{axis} actual - {axis} predicted|")
    a2.set_xlabel(f"{part_name} (of {len(part)})")
    a2.set_ylabel("max error (mm)")
    a2.set_title(f"the worst position error of each {part_name}, per axis")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=7)
    paths.append(save_figure(fig, os.path.join(out_dir, "fig11_xyz_predicted_actual.png")))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    lo = segment_reduce(log.t_tension, log.tensions, edges, "min").min(axis=1)
    hi = segment_reduce(log.t_tension, log.tensions, edges, "max").max(axis=1)
    ax.fill_between(part, lo, hi, step="mid", color="tab:blue", alpha=0.25, label="range over all cables")
    ax.step(part, lo, where="mid", color="tab:blue", lw=1, label="lowest tension")
    ax.step(part, hi, where="mid", color="tab:orange", lw=1, label="highest tension")
    ax.axhline(robot.f_min.min(), color="r", ls="--", lw=1, label=f"f_min {robot.f_min.min():g} N")
    ax.axhline(robot.f_max.max(), color="r", ls=":", lw=1, label=f"f_max {robot.f_max.max():g} N")
    ax.set_xlabel(f"{part_name} (of {len(part)})")
    ax.set_ylabel("tension (N)")
    ax.set_title(f"{robot.name}: lowest and highest cable tension of each {part_name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    paths.append(save_figure(fig, os.path.join(out_dir, "tensions.png")))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    error = mm * np.linalg.norm(log.actual_pose[:, :3] - log.planned_pose[:, :3], axis=1)
    ax.plot(part, segment_reduce(log.t, error, edges, "max")[:, 0], ".-", lw=1, label="max")
    ax.plot(part, segment_reduce(log.t, error, edges, "rms")[:, 0], ".-", lw=1, label="RMS")
    ax.set_xlabel(f"{part_name} (of {len(part)})")
    ax.set_ylabel("position error (mm)")
    ax.set_title(f"{robot.name}: tracking error |p_actual - p_planned| of each {part_name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    paths.append(save_figure(fig, os.path.join(out_dir, "tracking_error.png")))
    return paths


def build_figures(result, out_dir: str) -> list[str]:
    """Top views of every layer (planned footprints, laid bricks coloured by placement error) and the errors."""

    seq = result.sequence
    bricks = seq.bricks
    err_mm = 1e3 * result.position_errors
    yaw_deg = np.degrees(result.yaw_errors)
    layers = len(seq.courses)
    corners = np.vstack([b.footprint() for b in bricks] + [np.atleast_2d(seq.supply)])
    extent = np.ptp(corners, axis=0) * 1.16  # the margins below
    # Each panel as tall as the plan is deep for its width (equal axes), plus room for the titles and
    # the legend: no blank band above or below a wide, shallow plan.
    height = float(np.clip(5.2 * extent[1] / max(extent[0], 1e-9), 1.5, 8.0)) + 1.6
    fig, axs = plt.subplots(1, layers, figsize=(5.2 * layers + 1.2, height), squeeze=False, layout="constrained")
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
        title = f"{seq.plan.name}, layer {layer + 1}: {len(idx)} bricks ({len(cut)} cut, 'c') over the plan (dotted)"
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        ax.set_anchor("N")  # under the title: the blank an equal aspect leaves goes below, where it is cropped
        ax.autoscale_view()
        ax.margins(0.08)
        # Below the axes: inside, the legend would cover bricks.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7, frameon=False)
    if laid:
        fig.colorbar(pc, ax=axs[0].tolist(), shrink=0.8, label="placement error (mm)")
    paths = [save_figure(fig, os.path.join(out_dir, "build_layers.png"))]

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
    paths.append(save_figure(fig, os.path.join(out_dir, "placement_errors.png")))
    return paths
