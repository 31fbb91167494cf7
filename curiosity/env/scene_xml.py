"""The CLEVR-Robot scene as MJCF: five rubber spheres, a table, four invisible walls, a point mass.

Every number here follows the original environment (see ``docs/environment.md`` and the original
repository it cites): the generated scene XML's compiler/option/default classes, the rubber
material, the light, the table plane, the walls rotated by exactly 1.57 rad (not pi/2; the slight
tilt is part of the original dynamics), five free-jointed spheres of radius 0.13 and density 1, and
the point-mass agent on two damped slide joints driven by motors with ctrlrange [-2, 2].

Unlike the original, the model is compiled once; object placement is written into ``qpos`` at
reset (``curiosity.env.physics``), which is equivalent to rebuilding the XML with new body
positions.
"""

from __future__ import annotations

from dataclasses import dataclass

from curiosity.world import (
    AGENT_HEIGHT,
    OBJECT_COLORS,
    OBJECT_RADIUS,
    TABLE_HEIGHT,
    WALL_X,
    WALL_Y_FAR,
    WALL_Y_NEAR,
)

OBJECT_RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (1.0, 0.1, 0.1, 1.0),
    "blue": (0.2, 0.5, 1.0, 1.0),
    "green": (0.2, 1.0, 0.0, 1.0),
    "purple": (0.8, 0.2, 1.0, 1.0),
    "cyan": (0.2, 1.0, 1.0, 1.0),
}

TIMESTEP = 0.01


@dataclass(frozen=True)
class SceneOptions:
    """Rendering-related switches of the scene (physics is never affected).

    Attributes:
        shadows: Whether the light casts shadow maps (the original's look; costs 5-25 ms a frame
            on a software renderer, so it is off by default).
        offscreen_size: Size of the off-screen framebuffer in pixels; must be at least the largest
            frame rendered.
        multisamples: Off-screen MSAA samples (MuJoCo's default is 4).
    """

    shadows: bool = False
    offscreen_size: int = 300
    multisamples: int = 4


def _sphere_bodies() -> str:
    bodies = []
    z = TABLE_HEIGHT + OBJECT_RADIUS
    for i, color in enumerate(OBJECT_COLORS):
        rgba = " ".join(f"{v:g}" for v in OBJECT_RGBA[color])
        bodies.append(
            f'    <body name="obj{i}" pos="0 0 {z:g}">\n'
            f'      <joint name="obj{i}_slide" type="free" damping="0.75" limited="false"/>\n'
            f'      <geom name="obj{i}_geom" type="sphere" size="{OBJECT_RADIUS:g} 0.05 0.05" '
            f'rgba="{rgba}" contype="1" conaffinity="1" material="rubber" density="1"/>\n'
            "    </body>"
        )
    return "\n".join(bodies)


def scene_xml(options: SceneOptions = SceneOptions()) -> str:
    """Build the MJCF string of the default CLEVR-Robot scene.

    Args:
        options: Rendering switches; they never change the physics.

    Returns:
        The MJCF document as a string.
    """
    shadow = "true" if options.shadows else "false"
    size = int(options.offscreen_size)
    return f"""<mujoco model="clevr_robot">
  <compiler inertiafromgeom="true" angle="radian" coordinate="local"/>
  <option timestep="{TIMESTEP:g}" gravity="0 0 -9.81" iterations="20" integrator="Euler"/>
  <visual>
    <global offwidth="{size}" offheight="{size}"/>
    <quality offsamples="{int(options.multisamples)}"/>
  </visual>
  <default>
    <joint armature="0.04" damping="1" limited="true"/>
    <geom friction="0.8 0.1 0.1" density="300" margin="0.002" condim="3" contype="0"
          conaffinity="0"/>
  </default>
  <asset>
    <material name="rubber" specular="0" shininess="0.1" reflectance="0"/>
  </asset>
  <worldbody>
    <light diffuse="0.5 0.5 0.5" pos="0 0 3" dir="0 0 -1" castshadow="{shadow}"/>
    <geom name="table" type="plane" pos="0 0.5 {TABLE_HEIGHT:g}" size="1 1 0.1"
          contype="1" conaffinity="1"/>
    <geom name="left_plane" type="plane" pos="{-WALL_X:g} 0 0" size="2 2 0.1" euler="0 1.57 0"
          rgba="1 1 1 0" contype="1" conaffinity="0"/>
    <geom name="right_plane" type="plane" pos="{WALL_X:g} 0 0" size="2 2 0.1" euler="0 -1.57 0"
          rgba="1 1 1 0" contype="1" conaffinity="0"/>
    <geom name="front_plane" type="plane" pos="0 {WALL_Y_FAR:g} 0" size="2 2 0.1"
          euler="1.57 0 0" rgba="1 1 1 0" contype="1" conaffinity="0"/>
    <geom name="behind_plane" type="plane" pos="0 {WALL_Y_NEAR:g} 0" size="2 2 0.1"
          euler="-1.57 0 0" rgba="1 1 1 0" contype="1" conaffinity="0"/>
{_sphere_bodies()}
    <body name="point_mass" pos="0 0 {AGENT_HEIGHT:g}">
      <joint name="pm_joint_x" type="slide" axis="1 0 0" damping="0.5" range="-10.3 10.3"/>
      <joint name="pm_joint_y" type="slide" axis="0 1 0" damping="0.5" range="-10.3 10.3"/>
      <geom name="pm" type="sphere" size="0.05" density="0.5" rgba="1 1 1 1" contype="1"
            conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="pm_joint_x" gear="1" ctrllimited="true" ctrlrange="-2 2"/>
    <motor joint="pm_joint_y" gear="1" ctrllimited="true" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
"""
