"""Mount presets: where a robot's base is fixed and which base DOFs an optimizer may move.

A task file names a preset with ``base: {mount: floor | wall | ceiling | free}``; the
preset gives the base's orientation (W, P, R) and its free DOFs, and the task's own
``initial`` (its ``xyz`` and ``wpr`` each), ``free`` and ``bounds`` override it::

    base:
      mount: ceiling
      initial: {xyz: [0, 0, 2000]}          # the ceiling's height; W = 180 deg comes from the preset
      bounds: {x: [-500, 500], y: [-500, 500], r: [-180, 180]}

Base poses are x, y, z [mm] and W, P, R [deg] about the fixed world axes,
``R = Rz(r) Ry(p) Rx(w)`` (see :mod:`robot_placement.poses`). The table :data:`MOUNTS`:

=========  ===============  ==============  ==================================================================
mount      W, P, R [deg]    free            the base
=========  ===============  ==============  ==================================================================
floor      0, 0, 0          x, y, r         upright on a floor z = const; slides on it and turns about z
wall       90, 0, 0         x, z, p         z axis horizontal, along -y: on a wall y = const, reaching to -y;
                                            slides on the wall and turns about the wall's normal (P, with R = 0)
ceiling    180, 0, 0        x, y, r         upside down under a ceiling z = const; slides on it, turns about z
free       0, 0, 0          x y z w p r     anywhere: all six DOFs
=========  ===============  ==============  ==================================================================

On the wall, W = 90 deg turns the base's z axis to world -y, and a turn of the
base about its own z axis is a change of P (``Rx(90) Rz(t) = Ry(-t) Rx(90)``);
P is the W, P, R singularity at +-90 deg, so keep a wall turn within
``bounds: {p: [-89, 89]}`` (a wall facing x: give ``initial.wpr: [90, 0, 90]`` and
``free: [y, z, p]``; P is then still the turn about the wall's normal). A planar
robot takes only ``floor`` (its base moves in x, y, r).

Another module (a study runner) may import :data:`MOUNTS` and :func:`apply_mount`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .exceptions import TaskError


@dataclass(frozen=True)
class Mount:
    """One mount preset.

    Attributes:
        wpr_deg: the base's W, P, R [deg] (world frame).
        free: the base DOFs an optimizer may move, names from ``x y z w p r``.
        description: one line for documents and reports.
    """

    wpr_deg: tuple[float, float, float]
    free: tuple[str, ...]
    description: str


MOUNTS: dict[str, Mount] = {
    "floor": Mount((0.0, 0.0, 0.0), ("x", "y", "r"), "upright on the floor: x, y and the yaw R free"),
    "wall": Mount(
        (90.0, 0.0, 0.0),
        ("x", "z", "p"),
        "on a wall y = const (base z axis along -y, W = 90 deg): x, z and the turn about the wall's normal (P)",
    ),
    "ceiling": Mount((180.0, 0.0, 0.0), ("x", "y", "r"), "upside down under the ceiling (W = 180 deg): x, y, R free"),
    "free": Mount((0.0, 0.0, 0.0), ("x", "y", "z", "w", "p", "r"), "anywhere: all six base DOFs free"),
}
"""The mount presets by name (see the module docstring for the table)."""

PLANAR_MOUNTS = ("floor",)


def apply_mount(base_spec: Mapping, planar: bool = False) -> dict:
    """The ``base`` mapping of a task file with its ``mount`` preset filled in (mm, deg, as in the file).

    The preset supplies ``initial.wpr`` (unless ``initial`` gives ``wpr``; a planar robot's ``r``) and
    ``free`` (unless given); ``initial.xyz`` defaults to the origin and ``bounds`` to none, as without a preset.

    Args:
        base_spec: the task's ``base`` mapping, possibly with ``mount``.
        planar: True for a planar robot (only ``floor``; its ``initial`` is ``{xy: .., r: ..}``).

    Returns:
        a new mapping without ``mount``; ``base_spec`` itself when it has no ``mount``.

    Raises:
        TaskError: an unknown preset, or one that a planar robot cannot take.
    """
    if "mount" not in base_spec:
        return dict(base_spec)
    name = base_spec["mount"]
    if not isinstance(name, str) or name not in MOUNTS:
        raise TaskError(f"base.mount {name!r} is not a mount preset; use one of: {', '.join(MOUNTS)}")
    if planar and name not in PLANAR_MOUNTS:
        raise TaskError(
            f"base.mount {name!r}: a planar robot's base moves in its plane only (x, y, r); use mount: floor"
        )
    mount = MOUNTS[name]
    out = {k: v for k, v in base_spec.items() if k != "mount"}
    initial = out.get("initial")
    if planar:
        out.setdefault("free", list(("x", "y", "r")))
        return out
    if initial is None:
        out["initial"] = {"xyz": [0.0, 0.0, 0.0], "wpr": list(mount.wpr_deg)}
    elif isinstance(initial, Mapping) and "wpr" not in initial:
        out["initial"] = {**initial, "wpr": list(mount.wpr_deg)}
    out.setdefault("free", list(mount.free))
    return out
