"""Small serial-chain URDFs for the tests: base_link -> link_1 .. link_n -> tool0, links without visuals."""

import numpy as np

HALF = np.pi / 2

# ABB IRB2400, ROS-Industrial style (joints about z, y, y, x, y, x): (origin xyz, origin rpy, axis) of
# joints 1..6, then the tool origin (xyz, rpy); its published OPW parameters are a1 = 0.1, a2 = -0.135,
# b = 0, c1 = 0.615, c2 = 0.705, c3 = 0.755, c4 = 0.085.
IRB2400_JOINTS = [
    ((0, 0, 0), (0, 0, 0), (0, 0, 1)),
    ((0.1, 0, 0.615), (0, 0, 0), (0, 1, 0)),
    ((0, 0, 0.705), (0, 0, 0), (0, 1, 0)),
    ((0, 0, 0.135), (0, 0, 0), (1, 0, 0)),
    ((0.755, 0, 0), (0, 0, 0), (0, 1, 0)),
    ((0.085, 0, 0), (0, 0, 0), (1, 0, 0)),
]
IRB2400_TOOL = ((0, 0, 0), (0, HALF, 0))


def chain_urdf(joints, tool, *, name: str = "arm", types=None, limit: float = np.pi) -> str:
    """The URDF text of a chain of joints (origin xyz, origin rpy, axis), joint limits +-limit [rad]."""
    n = len(joints)
    types = types or ["revolute"] * n

    def f(v):
        return " ".join(repr(float(x)) for x in v)

    parts = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base_link"/>']
    parts += [f'  <link name="link_{i}"/>' for i in range(1, n + 1)] + ['  <link name="tool0"/>']
    for i, ((xyz, rpy, axis), kind) in enumerate(zip(joints, types, strict=True), start=1):
        parent = "base_link" if i == 1 else f"link_{i - 1}"
        parts += [
            f'  <joint name="joint_{i}" type="{kind}">',
            f'    <parent link="{parent}"/><child link="link_{i}"/>',
            f'    <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/><axis xyz="{f(axis)}"/>',
            f'    <limit lower="{-float(limit)!r}" upper="{float(limit)!r}" effort="100" velocity="3"/>',
            "  </joint>",
        ]
    parts += [
        '  <joint name="joint_tool0" type="fixed">',
        f'    <parent link="link_{n}"/><child link="tool0"/>',
        f'    <origin xyz="{f(tool[0])}" rpy="{f(tool[1])}"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(parts)
