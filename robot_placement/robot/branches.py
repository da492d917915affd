"""IK branches: the sign tests that split a serial arm's inverse kinematics into discrete families.

A branch is one combination of signs of the robot's tests (shoulder front/back, elbow up/down,
wrist flip); its name joins the tests' labels, e.g. ``front-up-noflip``. Tests come from a robot
data file (``branches:``) or, for 6-joint arms without one, from :func:`default_branch_tests`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import RobotNotFoundError
from ..kinematics import Chain, Frames, cross, joint_axis, sample_configurations

# a default branch test whose value is below this fraction of the arm's reach (or its square) at most
# of DEGENERATE_SAMPLES random configurations is identically zero for this arm: it is left out
DEGENERATE_TEST = 1e-9
DEGENERATE_SAMPLES = 64


@dataclass(frozen=True)
class BranchTest:
    """One sign test that splits IK solutions in two families.

    Types (joints numbered from 1 along the chain, ``o_j``/``z_j`` the origin and
    rotation axis of joint j in the base frame, ``c`` the origin of joint ``point``):

    * ``joint_sign``: sign of ``sin(u_joint)`` (wrist flip, planar elbow);
    * ``shoulder``: sign of ``(c - o_a) . (z_a x z_b)``, whether the wrist point
      is in front of or behind the first axis;
    * ``elbow``: sign of ``((o_b - o_a) x (c - o_b)) . z_a``, which side of the
      shoulder-wrist line the elbow is on.
    """

    name: str
    type: str
    joints: tuple[int, ...]
    point: int | None
    pos: str
    neg: str


def default_branch_tests(model: pin.Model, chain: Chain | None = None) -> tuple[BranchTest, ...]:
    """Shoulder, elbow and wrist tests for 6-joint arms, the joint signs of SRS 7-joint arms; none otherwise.

    Used for arms without a data file; the labels are neutral (``sp``/``sn`` for
    the positive/negative sign of the shoulder test, ``ep``/``en``, ``wp``/``wn``)
    because their meaning depends on the arm's zero pose. A test that is zero at
    every configuration of this arm (its geometry is not the one the test assumes,
    e.g. a humanoid arm whose elbow is joint 4) is left out: its sign would be
    rounding noise (:data:`DEGENERATE_TEST`).

    Args:
        chain: the model's chain (built here when None).
    """
    if model.nv != 6:
        return ()
    # The elbow's far end is the wrist centre (joint 5) for a spherical wrist,
    # or joint 4 where its axis is parallel to joints 2 and 3 (UR-like arms,
    # whose first three parallel axes form a planar 3R chain).
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axes = [data.oMi[j].rotation @ joint_axis(model.joints[j]) for j in (2, 4)]
    ur_like = abs(abs(float(axes[0] @ axes[1])) - 1.0) < 1e-9
    point = 4 if ur_like else 5
    # the shoulder test needs a point whose side of axis 1 tells the two J1 solutions apart: the
    # wrist centre (joint 5) of a spherical wrist; for a UR-like arm the point where axes 5 and 6
    # meet (the UR closed form's shoulder solutions differ by its side), the origin of joint 6 in
    # example-robot-data's URDFs (joint 5's lies where axes 4 and 5 meet: both shoulder solutions of
    # 132 in 1000 random UR5 targets got one label) but of joint 5 in ur_description's newer ones
    # (joint 6's lies at the flange: 5% of the solutions got the other shoulder's label)
    shoulder_point = 6 if ur_like else 5
    if ur_like:
        w6 = data.oMi[6].rotation @ joint_axis(model.joints[6])
        off = data.oMi[5].translation - data.oMi[6].translation
        size = sum(np.linalg.norm(data.oMi[j + 1].translation - data.oMi[j].translation) for j in range(1, 6))
        if np.linalg.norm(off - (off @ w6) * w6) <= 1e-9 * max(size, 1e-300):  # joint 5's origin is on axis 6
            shoulder_point = 5
    tests = (
        BranchTest("shoulder", "shoulder", (1, 2), shoulder_point, "sp", "sn"),
        BranchTest("elbow", "elbow", (2, 3), point, "ep", "en"),
        BranchTest("wrist", "joint_sign", (5,), None, "wp", "wn"),
    )
    chain = Chain(model, model.nframes - 1) if chain is None else chain
    U = sample_configurations(model.lowerPositionLimit, model.upperPositionLimit, DEGENERATE_SAMPLES, 0)
    f = chain.frames(U)
    scale = max(chain.reach, 1e-300)
    keep = []
    for t in tests:
        # shoulder values are lengths [m], elbow values areas [m^2]; a joint's sine is never degenerate
        unit = {"shoulder": scale, "elbow": scale * scale}.get(t.type)
        if unit is None or np.median(np.abs(branch_value(t, U, f))) > DEGENERATE_TEST * unit:
            keep.append(t)
    return tuple(keep)


_BRANCH_TEST_KEYS = {
    "joint_sign": {"name", "type", "joint", "pos", "neg"},
    "shoulder": {"name", "type", "joints", "point", "pos", "neg"},
    "elbow": {"name", "type", "joints", "point", "pos", "neg"},
}


def parse_branch_tests(raw, where: str) -> tuple[BranchTest, ...]:
    """The ``branches`` list of a robot data file; every problem is a RobotNotFoundError naming the test."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise RobotNotFoundError(f"{where}: branches must be a list of branch tests, got {str(raw)[:60]!r}")
    tests = []
    for i, item in enumerate(raw):
        try:
            tests.append(_parse_branch_test(item, where))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise RobotNotFoundError(
                f"{where}: branch test {i + 1}: {e}; a test needs name, type, pos, neg and joint (joint_sign) "
                "or joints: [a, b] and point (shoulder, elbow)"
            ) from None
    names = [t.name for t in tests]
    if len(set(names)) != len(names):
        raise RobotNotFoundError(f"{where}: two branch tests are named alike ({names}); give each its own name")
    branch_names = ["-".join(c) for c in itertools.product(*[(t.pos, t.neg) for t in tests])] if tests else []
    clash = sorted({b for b in branch_names if branch_names.count(b) > 1 or b in ("auto", "mixed")})
    if clash:
        raise RobotNotFoundError(
            f"{where}: the branch labels give the branch name(s) {clash} twice or as a keyword (auto, mixed); "
            "use other pos/neg labels"
        )
    return tuple(tests)


def _parse_branch_test(item, where: str) -> BranchTest:
    if not isinstance(item, dict):
        raise ValueError(f"it must be a mapping, got {str(item)[:60]!r}")
    kind = item.get("type")
    if kind not in _BRANCH_TEST_KEYS:
        raise ValueError(f"type {kind!r} is not joint_sign, shoulder or elbow")
    missing = _BRANCH_TEST_KEYS[kind] - set(item)
    unknown = set(item) - _BRANCH_TEST_KEYS[kind]
    if missing or unknown:
        parts = [f"no {', '.join(sorted(missing))}"] if missing else []
        parts += [f"unknown key(s) {sorted(map(str, unknown))}"] if unknown else []
        raise ValueError(f"a {kind} test has {' and '.join(parts)}")

    def joint_number(v, key: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{key} must be a joint number (1 for the first joint), got {v!r}")
        return v

    if kind == "joint_sign":
        joints, point = (joint_number(item["joint"], "joint"),), None
    else:
        raw = item["joints"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ValueError(f"a {kind} test takes joints: [a, b], two joint numbers, got {str(raw)[:40]}")
        joints = tuple(joint_number(j, "joints") for j in raw)
        if joints[0] == joints[1]:
            raise ValueError(f"a {kind} test needs two different joints, got {list(joints)}")
        point = joint_number(item["point"], "point")
    labels = [item[k] for k in ("name", "pos", "neg")]
    if not all(isinstance(v, (str, int)) and not isinstance(v, bool) and str(v) for v in labels):
        raise ValueError(f"name, pos and neg must be words, got {labels}")
    if str(item["pos"]) == str(item["neg"]):
        raise ValueError(f"pos and neg must differ, both are {str(item['pos'])!r}")
    return BranchTest(str(item["name"]), kind, joints, point, str(item["pos"]), str(item["neg"]))


def branch_value(t: BranchTest, u: np.ndarray, f: Frames | None) -> np.ndarray:
    """The signed value of test t at configurations u [rad], shape (..., nv) -> (...).

    Args:
        f: the chain's frames at u (needed by the shoulder and elbow tests).
    """
    if t.type == "joint_sign":
        return np.sin(u[..., t.joints[0] - 1])
    a, b = t.joints[0] - 1, t.joints[1] - 1
    c = f.p[..., t.point - 1, :]
    if t.type == "shoulder":
        v1, v2, v3 = c - f.p[..., a, :], f.z[..., a, :], f.z[..., b, :]
    else:  # elbow
        v1, v2, v3 = f.p[..., b, :] - f.p[..., a, :], c - f.p[..., b, :], f.z[..., a, :]
    return np.einsum("...i,...i->...", cross(v1, v2), v3)


def branch_names(tests: tuple[BranchTest, ...]) -> tuple[str, ...]:
    """Every combination of the tests' labels, e.g. ``front-up-noflip``; ``("any",)`` without tests."""
    if not tests:
        return ("any",)
    return tuple("-".join(c) for c in itertools.product(*[(t.pos, t.neg) for t in tests]))
