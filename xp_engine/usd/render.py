"""Headless picture of an exported stage: read it back with ``pxr`` and draw it with matplotlib (no GPU, no viewer).

    python -m xp_engine.usd.render --stage run.usda --out docs/images/usd_scene.png [--time T] [--region X0 X1 Y0 Y1]

Everything drawn comes from the stage file itself: the terrain mesh (points, triangles, displayColor), every robot
primitive (Cube, Sphere, Cylinder, Capsule) placed with its world transform at time code ``--time``, and each depth
camera's viewing direction. Faces are flat-shaded with one directional light; matplotlib sorts them back to front.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from xp_engine.usd.rollout_usd import CAMERA_NAME, ROBOTS_PATH
from xp_engine.usd.terrain_usd import GROUND_PATH

MAX_TRIANGLES = 300_000
"""Terrain triangles matplotlib can sort in reasonable time; larger regions raise and ask for ``--region``."""

_LIGHT = np.array([0.4, -0.3, 0.87]) / np.linalg.norm([0.4, -0.3, 0.87])


def _world_points(local: np.ndarray, matrix) -> np.ndarray:
    """Local points [P, 3] -> world [P, 3] through a Gf.Matrix4d (USD row-vector convention: p' = p M)."""
    m = np.array(matrix, dtype=np.float64)
    return local @ m[:3, :3] + m[3, :3]


def _ring(radius: float, z: float, sides: int) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(sides, z)], axis=1)


def _primitive_faces(prim: Usd.Prim, time) -> list[np.ndarray]:
    """Local-frame polygons (each [k, 3]) approximating a Cube / Sphere / Cylinder / Capsule prim."""
    if prim.IsA(UsdGeom.Cube):
        h = 0.5 * UsdGeom.Cube(prim).GetSizeAttr().Get(time)
        c = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
        quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
        return [c[list(q)] for q in quads]
    if prim.IsA(UsdGeom.Sphere):
        r = UsdGeom.Sphere(prim).GetRadiusAttr().Get(time)
        lat = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 5)
        rings = [_ring(r * np.cos(t), r * np.sin(t), 8) for t in lat]
        return [np.concatenate([rings[k][[s, (s + 1) % 8]], rings[k + 1][[(s + 1) % 8, s]]])
                for k in range(len(rings) - 1) for s in range(8)]
    if prim.IsA(UsdGeom.Cylinder) or prim.IsA(UsdGeom.Capsule):
        g = UsdGeom.Cylinder(prim) if prim.IsA(UsdGeom.Cylinder) else UsdGeom.Capsule(prim)
        r, height = g.GetRadiusAttr().Get(time), g.GetHeightAttr().Get(time)
        half = 0.5 * height + (r if prim.IsA(UsdGeom.Capsule) else 0.0)  # a capsule drawn as its bounding cylinder
        axis = {"X": (1, 2, 0), "Y": (2, 0, 1), "Z": (0, 1, 2)}[g.GetAxisAttr().Get(time)]
        lo, hi = _ring(r, -half, 12), _ring(r, half, 12)
        faces = [lo[::-1], hi] + [np.stack([lo[s], lo[(s + 1) % 12], hi[(s + 1) % 12], hi[s]]) for s in range(12)]
        order = np.argsort(axis)  # local z axis of the ring -> the prim's axis
        return [f[:, order] for f in faces]
    return []


def _display_color(gprim: UsdGeom.Gprim, time) -> np.ndarray:
    colors = gprim.GetDisplayColorAttr().Get(time)
    return np.array(colors[0], dtype=np.float64) if colors else np.array([0.6, 0.6, 0.6])


def load_scene(stage_path: str, time_code: float | None = None):
    """Terrain and robot geometry of a stage at ``time_code`` (default: its end time code).

    Returns (terrain_vertices [V, 3] m, terrain_triangles [T, 3], terrain_colors [V, 3] or None,
    robot_polygons list of [k, 3] m, robot_colors [P, 3], camera_rays list of (origin [3], direction [3])).
    """
    stage = Usd.Stage.Open(str(stage_path))
    if stage is None:
        raise ValueError(f"cannot open USD stage {stage_path!r}")
    time = Usd.TimeCode(stage.GetEndTimeCode() if time_code is None else time_code)
    mesh = UsdGeom.Mesh.Get(stage, GROUND_PATH)
    if not mesh:
        raise ValueError(f"stage {stage_path!r} has no terrain mesh at {GROUND_PATH}")
    points = np.array(mesh.GetPointsAttr().Get(time), dtype=np.float64)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(time))
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(time))
    if not np.all(counts == 3):
        raise ValueError(f"terrain mesh of {stage_path!r} has non-triangle faces; expected the exporter's triangles")
    colors = mesh.GetDisplayColorPrimvar()
    vertex_colors = None
    if colors and colors.GetInterpolation() == UsdGeom.Tokens.vertex:
        vertex_colors = np.array(colors.Get(time), dtype=np.float64)
    cache = UsdGeom.XformCache(time)
    polygons, poly_colors, rays = [], [], []
    robots = stage.GetPrimAtPath(ROBOTS_PATH)
    for prim in Usd.PrimRange(robots) if robots else []:
        if prim.IsA(UsdGeom.Gprim):
            m = cache.GetLocalToWorldTransform(prim)
            color = _display_color(UsdGeom.Gprim(prim), time)
            for face in _primitive_faces(prim, time):
                polygons.append(_world_points(face, m))
                poly_colors.append(color)
        elif prim.IsA(UsdGeom.Camera) and prim.GetName() == CAMERA_NAME:
            m = cache.GetLocalToWorldTransform(prim)
            origin = _world_points(np.zeros((1, 3)), m)[0]
            rays.append((origin, _world_points(np.array([[0.0, 0.0, -1.0]]), m)[0] - origin))
    return points, indices.reshape(-1, 3), vertex_colors, polygons, np.array(poly_colors).reshape(-1, 3), rays


def _shade(polys: np.ndarray | list, colors: np.ndarray) -> np.ndarray:
    """Flat shading: colour x (0.45 + 0.55 |n . light|) per polygon (first three vertices give the normal)."""
    p = np.array([poly[:3] for poly in polys]) if isinstance(polys, list) else polys[:, :3]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return np.clip(colors * (0.45 + 0.55 * np.abs(n @ _LIGHT))[:, None], 0.0, 1.0)


def render_stage(stage_path: str, out_path: str, *, time_code: float | None = None,
                 region: tuple[float, float, float, float] | None = None, margin_m: float = 2.0,
                 elev_deg: float = 38.0, azim_deg: float = -125.0, dpi: int = 150) -> Path:
    """Draw the stage at ``time_code`` to a PNG; returns the path.

    Args:
        stage_path: Exported stage (.usda / .usdc / .usd).
        out_path: PNG to write; its folder must exist.
        time_code: Time code to draw; None = the stage's end time code.
        region: World (x0, x1, y0, y1) [m] of terrain to draw; None = the robots' extent plus ``margin_m``
            (the whole map if there are no robots).
        margin_m: Margin [m] around the robots when ``region`` is None.
        elev_deg: matplotlib view elevation [deg].
        azim_deg: matplotlib view azimuth [deg].
        dpi: Output resolution [dots per inch] of the 10 x 6.5 inch figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    out = Path(out_path)
    if not out.parent.is_dir():
        raise ValueError(f"out path {str(out)!r}: folder {str(out.parent)!r} does not exist")
    verts, tris, vcolors, polys, pcolors, rays = load_scene(stage_path, time_code)
    if region is None and polys:
        allp = np.concatenate(polys)
        region = (allp[:, 0].min() - margin_m, allp[:, 0].max() + margin_m,
                  allp[:, 1].min() - margin_m, allp[:, 1].max() + margin_m)
    if region is not None:
        x0, x1, y0, y1 = region
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"region must be (x0, x1, y0, y1) with x0 < x1 and y0 < y1, got {region}")
        inside = (verts[:, 0] >= x0) & (verts[:, 0] <= x1) & (verts[:, 1] >= y0) & (verts[:, 1] <= y1)
        tris = tris[inside[tris].all(axis=1)]
        keep = [k for k, poly in enumerate(polys) if x0 <= poly[:, 0].mean() <= x1 and y0 <= poly[:, 1].mean() <= y1]
        polys, pcolors = [polys[k] for k in keep], pcolors[keep]
        rays = [(o, d) for o, d in rays if x0 <= o[0] <= x1 and y0 <= o[1] <= y1]
    if len(tris) > MAX_TRIANGLES:
        raise ValueError(f"{len(tris)} terrain triangles in view (limit {MAX_TRIANGLES}); pass a smaller --region")
    if len(tris) == 0:
        raise ValueError(f"no terrain triangles inside region {region}")
    tri_xyz = verts[tris]
    base = vcolors[tris].mean(axis=1) if vcolors is not None else np.full((len(tris), 3), 0.6)
    all_polys = list(tri_xyz) + polys
    all_colors = np.concatenate([_shade(tri_xyz, base), _shade(polys, pcolors) if polys else np.zeros((0, 3))])

    fig = plt.figure(figsize=(10, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # keep the camera rays above the (already depth-sorted) faces
    ax.add_collection3d(Poly3DCollection(all_polys, facecolors=all_colors, edgecolors="none", linewidths=0.0,
                                       antialiased=False))  # antialiasing leaves seams between triangles
    for origin, direction in rays:
        tip = origin + 0.5 * direction
        ax.plot([origin[0], tip[0]], [origin[1], tip[1]], [origin[2], tip[2]], color="red", linewidth=1.2, zorder=5)
    lo = tri_xyz.reshape(-1, 3).min(axis=0)
    hi = tri_xyz.reshape(-1, 3).max(axis=0)
    if polys:
        hi[2] = max(hi[2], np.concatenate(polys)[:, 2].max())
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_zticks(np.round(np.linspace(lo[2], hi[2], 3), 2))
    ax.set_box_aspect((hi[0] - lo[0], hi[1] - lo[1], max(hi[2] - lo[2], 0.05) * 1.5))
    ax.view_init(elev=elev_deg, azim=azim_deg)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{Path(stage_path).name}: {len(rays)} robots in view, time code "
                 f"{'end' if time_code is None else f'{time_code:g}'}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    """CLI: ``--stage``, ``--out``, optional ``--time``, ``--region X0 X1 Y0 Y1``, ``--elev``, ``--azim``."""
    parser = argparse.ArgumentParser(prog="python -m xp_engine.usd.render", description=__doc__.split("\n")[0])
    parser.add_argument("--stage", required=True, help="exported .usda / .usdc / .usd stage")
    parser.add_argument("--out", required=True, help="output PNG")
    parser.add_argument("--time", type=float, default=None, help="time code to draw (default: the last)")
    parser.add_argument("--region", type=float, nargs=4, default=None, metavar=("X0", "X1", "Y0", "Y1"),
                        help="world xy window of terrain to draw [m] (default: around the robots)")
    parser.add_argument("--elev", type=float, default=38.0, help="view elevation [deg]")
    parser.add_argument("--azim", type=float, default=-125.0, help="view azimuth [deg]")
    args = parser.parse_args(argv)
    if not Path(args.stage).is_file():
        parser.error(f"--stage {args.stage!r} does not exist")
    try:
        path = render_stage(args.stage, args.out, time_code=args.time,
                            region=tuple(args.region) if args.region else None, elev_deg=args.elev,
                            azim_deg=args.azim)
    except ValueError as err:
        parser.error(str(err))
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
