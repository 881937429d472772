<!--
  mid: the mid-complexity arena of the paper (Fig. 4b). Four convex mesh obstacles (rocks, a
  pillar, a prism) stand between the spawn region (bottom) and the goal region (top), with clear
  routes of at least 0.7 m between them.

  Playable area 4 m x 4 m (x, y in [-2, 2]), walled on all four sides.
  Conventions: docs/ARENAS.md. Check with: mh-mujoco check-arena assets/arenas/mid.xml
-->
<mujoco model="mid">
  <compiler angle="degree" meshdir="../meshes"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.62 0.64 0.66" rgb2="0.54 0.56 0.58"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <mesh name="rock_1" file="rock_1.obj"/>
    <mesh name="rock_5" file="rock_5.obj"/>
    <mesh name="pillar_hex" file="pillar_hex.obj"/>
    <mesh name="prism_tri" file="prism_tri.obj"/>
    <material name="rock" rgba="0.55 0.45 0.35 1"/>
    <material name="wall" rgba="0.25 0.27 0.3 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="1 -1 6" dir="-0.2 0.2 -1" directional="true" diffuse="0.5 0.5 0.5"/>
    <camera name="top" pos="0 0 6.5" xyaxes="1 0 0 0 1 0"/>

    <!-- Rule floor: a plane named "floor". -->
    <geom name="floor" type="plane" size="2.5 2.5 0.1" material="floor"/>

    <!-- Rule bounds: the playable rectangle, pos x y +- size[0], size[1]. Sites never collide. -->
    <site name="bounds" type="box" pos="0 0 0.001" size="2 2 0.001" rgba="0 0 0 0"/>

    <!-- Regions: robots start in the spawn region, goals are sampled in the goal region. -->
    <site name="spawn_region" type="box" pos="0 -1.5 0.002" size="1.9 0.4 0.001"
          rgba="0.2 0.4 0.9 0.25"/>
    <site name="goal_region" type="box" pos="0 1.25 0.002" size="1.9 0.65 0.001"
          rgba="0.2 0.8 0.3 0.25"/>

    <!-- Boundary walls, just outside the bounds: they contain the robots, no penalty. -->
    <body name="walls">
      <geom name="wall_north" type="box" pos="0 2.05 0.15" size="2.1 0.05 0.15" material="wall"/>
      <geom name="wall_south" type="box" pos="0 -2.05 0.15" size="2.1 0.05 0.15" material="wall"/>
      <geom name="wall_east" type="box" pos="2.05 0 0.15" size="0.05 2 0.15" material="wall"/>
      <geom name="wall_west" type="box" pos="-2.05 0 0.15" size="0.05 2 0.15" material="wall"/>
    </body>

    <!-- Obstacles: every collidable geom besides the floor and walls. Contact costs -10.
         Meshes rest on z = 0 in their own frame (tools/make_meshes.py). -->
    <body name="obstacles">
      <geom name="rock_left" type="mesh" mesh="rock_1" pos="-1.1 -0.35 0" euler="0 0 20"
            material="rock"/>
      <geom name="pillar_centre" type="mesh" mesh="pillar_hex" pos="0 -0.15 0" material="rock"/>
      <geom name="rock_right" type="mesh" mesh="rock_5" pos="1.1 -0.5 0" euler="0 0 -35"
            material="rock"/>
      <geom name="prism_top" type="mesh" mesh="prism_tri" pos="0.6 0.35 0" euler="0 0 15"
            material="rock"/>
    </body>
  </worldbody>
</mujoco>
