"""The view's scene as Foxglove's messages: each of our entities (csfd.view.scene) as a
`foxglove.SceneEntity` with its primitives, a scene as a `foxglove.SceneUpdate`, and the
timestamp and pose every Foxglove message of ours is built with (the game log's too)."""

from __future__ import annotations

import math

import foxglove.messages as fm

from csfd.view.scene import FIELD_FRAME, LINE_Z_M, Entity, Polyline, Rgba, Scene


def _colour(c: Rgba) -> fm.Color:
    return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])


def timestamp(t_ns: int) -> fm.Timestamp:
    """`t_ns` (ns since the epoch) as Foxglove's timestamp."""
    return fm.Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def pose(x: float, y: float, z: float, yaw_rad: float = 0.0) -> fm.Pose:
    """A pose in the field frame, turned by `yaw_rad` about z."""
    half = yaw_rad / 2.0
    return fm.Pose(
        position=fm.Vector3(x=x, y=y, z=z),
        orientation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
    )


def _line(p: Polyline) -> fm.LinePrimitive:
    points = [fm.Point3(x=x, y=y, z=LINE_Z_M) for x, y in p.points]
    if p.dashed:
        kind = fm.LinePrimitiveLineType.LineList
    elif p.closed:
        kind = fm.LinePrimitiveLineType.LineLoop
    else:
        kind = fm.LinePrimitiveLineType.LineStrip
    return fm.LinePrimitive(type=kind, pose=pose(0.0, 0.0, 0.0), thickness=p.width_m,
                            points=points, color=_colour(p.colour))  # fmt: skip


def _entity(e: Entity, stamp: fm.Timestamp) -> fm.SceneEntity:
    cubes = [
        fm.CubePrimitive(
            pose=pose(b.centre[0], b.centre[1], b.base_z_m + b.height_m / 2.0),
            size=fm.Vector3(x=b.size_x_m, y=b.size_y_m, z=b.height_m),
            color=_colour(b.colour),
        )
        for b in e.boxes
    ]
    spheres, cylinders = [], []
    for d in e.discs:
        at = pose(d.centre[0], d.centre[1], d.height_m / 2.0)
        size = fm.Vector3(x=2 * d.radius_m, y=2 * d.radius_m, z=d.height_m)
        if d.sphere:
            spheres.append(fm.SpherePrimitive(pose=at, size=size, color=_colour(d.colour)))
        else:
            cylinders.append(
                fm.CylinderPrimitive(
                    pose=at, size=size, bottom_scale=1.0, top_scale=1.0, color=_colour(d.colour)
                )  # fmt: skip
            )
    arrows = [
        fm.ArrowPrimitive(
            pose=pose(a.start[0], a.start[1], a.z_m, a.heading_rad),
            shaft_length=0.75 * a.length_m,
            shaft_diameter=0.04,
            head_length=0.25 * a.length_m,
            head_diameter=0.1,
            color=_colour(a.colour),
        )  # fmt: skip
        for a in e.arrows
    ]
    texts = [
        fm.TextPrimitive(
            pose=pose(t.position[0], t.position[1], t.z_m),
            billboard=True,
            font_size=t.size_m,
            color=_colour(t.colour),
            text=t.text,
        )  # fmt: skip
        for t in e.labels
    ]
    return fm.SceneEntity(
        timestamp=stamp, frame_id=FIELD_FRAME, id=e.id, lines=[_line(p) for p in e.lines],
        cubes=cubes, spheres=spheres, cylinders=cylinders, arrows=arrows, texts=texts,
    )  # fmt: skip


def to_scene_update(s: Scene, stamp_ns: int) -> fm.SceneUpdate:
    """`s` as a foxglove.SceneUpdate, every entity stamped `stamp_ns` (ns since the epoch)."""
    stamp = timestamp(stamp_ns)
    deletions = [
        fm.SceneEntityDeletion(timestamp=stamp, type=fm.SceneEntityDeletionType.MatchingId, id=i)
        for i in s.deletions
    ]
    return fm.SceneUpdate(deletions=deletions, entities=[_entity(e, stamp) for e in s.entities])
