"""The robot's link shapes from its URDF (model/meshes.py), for the 3-D figures and the view:
mesh files found as ROS tools find them, primitives built to their sizes, and every shape moved
with its link as Pinocchio places the link on the composed robot.urdf."""

from __future__ import annotations

import math
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import poseopt
from poseopt.model.meshes import link_shapes, resolve_mesh

pin = pytest.importorskip("pinocchio")


def test_the_kr210s_shapes_are_its_meshes_moved_with_its_links_as_pinocchio_places_them():
    scenario = poseopt.load_scenario("kr210")
    meshes = scenario.cell.meshes
    assert [s.link for s in meshes.shapes] == ["base_link"] + [f"link_{i}" for i in range(1, 7)] + ["spindle"]
    assert meshes.missing == ()  # (the visual COLLADA meshes give way to the collision STLs)
    assert all(len(s.faces) > 100 for s in meshes.shapes)
    names = tuple(scenario.robot.names)
    model = pin.buildModelFromXML(scenario.cell.urdf)
    data = model.createData()
    rng = np.random.default_rng(7)
    q = rng.uniform(scenario.robot.lower.clip(-2.0), scenario.robot.upper.clip(max=2.0), size=(4, len(names)))
    poses = meshes.poses(names, q)
    for qi, pose in zip(q, poses):
        qp = pin.neutral(model)
        for name, v in zip(names, qi):
            qp[model.idx_qs[model.getJointId(name)]] = v
        pin.framesForwardKinematics(model, data, qp)
        for shape, T in zip(meshes.shapes, pose):
            placed = data.oMf[model.getFrameId(shape.link, pin.FrameType.BODY)]
            assert np.allclose(T[:3, :3], placed.rotation, atol=1e-12)
            assert np.allclose(T[:3, 3], placed.translation, atol=1e-12)
            assert np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])
    # a shape rides on its link: the last arm link's mesh stays beside the flange in every pose,
    # and the tool's reaches from the flange to the TCP, along the tool axis, the spindle's width
    for qi in q:
        *_, (v6, _), (tool, _) = meshes.world(names, qi)
        flange, tcp = (scenario.robot.point(frame, qi[None])[0] for frame in ("flange", "tcp"))
        assert np.linalg.norm(v6 - flange, axis=1).max() < 0.25  # [m] (link_6: a 0.2 m disc)
        axis = (tcp - flange) / np.linalg.norm(tcp - flange)
        along = (tool - flange) @ axis
        assert along.min() == pytest.approx(0.0, abs=1e-9) and along.max() == pytest.approx(0.35, abs=1e-9)
        across = np.linalg.norm(tool - flange - np.outer(along, axis), axis=1)
        assert across.max() == pytest.approx(0.1, abs=1e-9)  # sqrt(2 I_zz / m) of the 50 kg, 0.25 kg m^2 spindle
        assert np.linalg.norm(tool[along > 0.3 + 1e-9] - tcp, axis=1).max() <= 0.05 + 1e-9  # the cutter


def test_package_uris_resolve_below_the_urdfs_nearest_folder_that_has_them(tmp_path):
    kr210 = Path(poseopt.load_scenario("kr210").cell.cell.folder)
    found = resolve_mesh("package://kuka_kr210_support/meshes/kr210l150/collision/link_2.stl", kr210)
    assert found == kr210.parent / "meshes/kr210l150/collision/link_2.stl"
    dist = metadata.distribution("example-robot-data")
    ur10 = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf"))
    found = resolve_mesh("package://example-robot-data/robots/ur_description/meshes/ur10/collision/base.stl", ur10)
    assert found is not None and found.is_file() and found.name == "base.stl"
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "a.stl").write_text("solid a\nendsolid a\n")
    assert resolve_mesh("parts/a.stl", tmp_path) == tmp_path / "parts" / "a.stl"
    assert resolve_mesh(f"file://{tmp_path / 'parts' / 'a.stl'}", None) == tmp_path / "parts" / "a.stl"
    assert resolve_mesh("package://nowhere/meshes/b.stl", tmp_path) is None


URDF = """<robot name="r">
  <link name="a"><visual><origin xyz="1 0 0" rpy="0 0 {yaw}"/>
    <geometry><box size="0.1 0.2 0.3"/></geometry></visual></link>
  <link name="b"><visual><geometry><cylinder radius="0.05" length="0.4"/></geometry></visual></link>
  <link name="c"><collision><geometry><sphere radius="0.2"/></geometry></collision></link>
  <link name="d"><visual><geometry><mesh filename="package://gone/d.stl"/></geometry></visual></link>
  <link name="e"/>
  <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
  <joint name="j3" type="fixed"><parent link="c"/><child link="d"/></joint>
  <joint name="j4" type="fixed"><parent link="d"/><child link="e"/></joint>
</robot>"""


def test_primitives_are_built_to_their_sizes_and_an_unfound_mesh_is_named(tmp_path):
    shapes, missing = link_shapes(URDF.format(yaw=math.pi / 2), tmp_path)
    by = {s.link: s for s in shapes}
    assert set(by) == {"a", "b", "c"} and missing == ("d",)  # e has no geometry: nothing to draw
    box = by["a"].vertices
    assert np.allclose(box.min(axis=0), [1.0 - 0.1, -0.05, -0.15]) and np.allclose(box.max(axis=0), [1.1, 0.05, 0.15])
    cylinder = by["b"].vertices
    assert np.allclose(np.ptp(cylinder, axis=0), [0.1, 0.1, 0.4], atol=2e-3)  # (24 sides)
    assert np.allclose(np.linalg.norm(by["c"].vertices, axis=1), 0.2)
