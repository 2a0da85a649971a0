"""`catalog`: check a user catalog file before use (`catalog check FILE`), render its classes (`catalog show`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def add(verbs) -> None:
    """The `catalog` verb's flags."""
    catalog = verbs.add_parser(
        "catalog", help="check or render a user catalog file (your own objects as meshes)",
        description="A user catalog is a YAML file of object classes, each a mesh (see "
                    "handover_drake/models/user_catalog.py and the README); a scenario lists such files in "
                    "`catalogs:`. `check` loads every class as the station would and prints its size, mass, "
                    "parts, inertia and what was fixed or guessed, or an error naming the class and field. "
                    "`show` renders each class with its parts coloured to PNGs.")
    actions = catalog.add_subparsers(dest="action", required=True, metavar="ACTION")
    check = actions.add_parser("check", help="load a catalog file and report each class")
    check.add_argument("file", metavar="FILE", help="the catalog YAML")
    show = actions.add_parser("show", help="render each class and its parts to PNGs")
    show.add_argument("file", metavar="FILE", help="the catalog YAML")
    show.add_argument("--out", metavar="DIR", default="out/catalog", help="where the PNGs go (default: %(default)s)")
    catalog.set_defaults(func=run)


def run(args) -> int:
    from handover_drake.models.catalog import load_catalog
    from handover_drake.models.user_catalog import read_catalog_file

    shipped = load_catalog()
    _, reports = read_catalog_file(args.file, shipped.named_colours, set(shipped.classes))
    if args.action == "check":
        for report in reports:
            print(describe(report))
        print(f"{len(reports)} class{'es' if len(reports) != 1 else ''} ok in {Path(args.file).resolve()}")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for report in reports:
        path = render_class(report, out)
        print(f"{report.name}: {path}")
    return 0


def describe(report) -> str:
    """A class's report as the lines `catalog check` prints."""
    size = " x ".join(f"{v * 100:.1f}" for v in report.size_m)
    made = "made" if not report.cached else "from the cache"
    lines = [f"{report.name}: {size} cm, {report.mass_kg:.3f} kg, volume {report.volume_m3 * 1e6:.1f} cm^3, "
             f"{'watertight' if report.watertight else 'not watertight'}, "
             f"{'known to the robot' if report.robot_knows else 'unknown to the robot'} "
             f"({made}{f' in {report.seconds:.1f} s' if not report.cached else ''})",
             "  parts: " + ", ".join(f"{p} ({faces} faces, {pieces} collision piece{'s' if pieces != 1 else ''})"
                                    for p, (faces, pieces) in report.parts.items()),
             "  principal inertia: " + ", ".join(f"{v:.3e}" for v in report.inertia_kg_m2) + " kg m^2"]
    lines += [f"  note: {note}" for note in report.notes]
    return "\n".join(lines)


def render_class(report, out: Path) -> Path:
    """Two views of a class's processed visual meshes, each part its own colour, as `out/<class>.png`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    folder = Path(report.mesh).parent
    colours = plt.get_cmap("tab10")
    figure = plt.figure(figsize=(9, 4.5))
    asset_dir = Path(report.asset_dir)
    for column, (elevation, azimuth) in enumerate(((25, -60), (60, 30))):
        axes = figure.add_subplot(1, 2, column + 1, projection="3d")
        lows, highs = [], []
        for k, part in enumerate(report.parts):
            mesh = trimesh.load(asset_dir / f"{part}.obj", force="mesh")
            axes.add_collection3d(Poly3DCollection(mesh.triangles, facecolor=colours(k % 10), edgecolor="none",
                                                   alpha=0.9, label=part))
            lows.append(mesh.vertices.min(axis=0))
            highs.append(mesh.vertices.max(axis=0))
        lo, hi = np.min(lows, axis=0), np.max(highs, axis=0)
        centre, half = (lo + hi) / 2, np.max(hi - lo) / 2
        axes.set_xlim(centre[0] - half, centre[0] + half)
        axes.set_ylim(centre[1] - half, centre[1] + half)
        axes.set_zlim(centre[2] - half, centre[2] + half)
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_xlabel("x (m)")
        axes.set_ylabel("y (m)")
        axes.set_zlabel("z (m)")
        if column == 0:
            handles = [plt.Rectangle((0, 0), 1, 1, color=colours(k % 10)) for k in range(len(report.parts))]
            axes.legend(handles, list(report.parts), loc="upper left", fontsize=8)
    figure.suptitle(f"{report.name} ({folder.name}/{Path(report.mesh).name}): "
                    + " x ".join(f"{v * 100:.1f}" for v in report.size_m) + " cm")
    path = out / f"{report.name}.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
