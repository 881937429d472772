<!--
  warehouse: our own arena, beyond the paper. Four shelf rows run from the loading dock
  (bottom, the spawn region) towards the back wall; each row is split by a cross aisle
  (y in [0.1, 0.6]). Aisles between rows are 0.5-0.6 m wide. A few mesh crates and a lump of
  rubble block some aisle ends, so some goals need a detour through the cross aisle.

  Shelves are collidable boxes (obstacles, -10 on contact); their orange labels are visual-only
  geoms (contype="0" conaffinity="0"), which are allowed anywhere and are not obstacles.

  Playable area 4 m x 4 m (x, y in [-2, 2]), walled on all four sides.
  Conventions: docs/ARENAS.md. Check with: mh-mujoco check-arena assets/arenas/warehouse.xml
-->
<mujoco model="warehouse">
  <compiler angle="degree" meshdir="../meshes"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.6 0.6 0.58" rgb2="0.56 0.56 0.54"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <mesh name="crate" file="crate.obj"/>
    <mesh name="rock_2" file="rock_2.obj"/>
    <material name="shelf" rgba="0.2 0.35 0.6 1"/>
    <material name="shelf_beam" rgba="0.95 0.55 0.1 1"/>
    <material name="crate" rgba="0.7 0.55 0.3 1"/>
    <material name="rubble" rgba="0.5 0.48 0.45 1"/>
    <material name="wall" rgba="0.25 0.27 0.3 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="1 -1 6" dir="-0.2 0.2 -1" directional="true" diffuse="0.5 0.5 0.5"/>
    <camera name="top" pos="0 0 6.5" xyaxes="1 0 0 0 1 0"/>

    <!-- Rule floor: a plane named "floor". -->
    <geom name="floor" type="plane" size="2.5 2.5 0.1" material="floor"/>

    <!-- Rule bounds: the playable rectangle, pos x y +- size[0], size[1]. Sites never collide. -->
    <site name="bounds" type="box" pos="0 0 0.001" size="2 2 0.001" rgba="0 0 0 0"/>

    <!-- Regions: robots start at the loading dock (spawn region), goals are sampled in the goal region. -->
    <site name="spawn_region" type="box" pos="0 -1.5 0.002" size="1.9 0.4 0.001"
          rgba="0.2 0.4 0.9 0.25"/>
    <!-- Goals are picking spots: in the aisles between the upper shelves and beyond them. -->
    <site name="goal_region" type="box" pos="0 1.25 0.002" size="1.9 0.65 0.001"
          rgba="0.2 0.8 0.3 0.25"/>

    <!-- Boundary walls, just outside the bounds: they contain the robots, no penalty. -->
    <body name="walls">
      <geom name="wall_north" type="box" pos="0 2.05 0.15" size="2.1 0.05 0.15" material="wall"/>
      <geom name="wall_south" type="box" pos="0 -2.05 0.15" size="2.1 0.05 0.15" material="wall"/>
      <geom name="wall_east" type="box" pos="2.05 0 0.15" size="0.05 2 0.15" material="wall"/>
      <geom name="wall_west" type="box" pos="-2.05 0 0.15" size="0.05 2 0.15" material="wall"/>
    </body>

    <!-- Obstacles: every collidable geom besides the floor and walls. Contact costs -10. -->
    <body name="obstacles">
      <!-- Shelf rows at x = -1.35, -0.45, 0.45, 1.35 (0.3 m deep, 0.6 m tall): a front part
           y in [-0.8, 0.1] and a back part y in [0.6, 1.45]. -->
      <geom name="shelf_0_front" type="box" pos="-1.35 -0.35 0.3" size="0.15 0.45 0.3"
            material="shelf"/>
      <geom name="beam_0_front" type="box" pos="-1.35 -0.35 0.605" size="0.03 0.44 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_0_back" type="box" pos="-1.35 1.025 0.3" size="0.15 0.425 0.3"
            material="shelf"/>
      <geom name="beam_0_back" type="box" pos="-1.35 1.025 0.605" size="0.03 0.415 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_1_front" type="box" pos="-0.45 -0.35 0.3" size="0.15 0.45 0.3"
            material="shelf"/>
      <geom name="beam_1_front" type="box" pos="-0.45 -0.35 0.605" size="0.03 0.44 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_1_back" type="box" pos="-0.45 1.025 0.3" size="0.15 0.425 0.3"
            material="shelf"/>
      <geom name="beam_1_back" type="box" pos="-0.45 1.025 0.605" size="0.03 0.415 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_2_front" type="box" pos="0.45 -0.35 0.3" size="0.15 0.45 0.3"
            material="shelf"/>
      <geom name="beam_2_front" type="box" pos="0.45 -0.35 0.605" size="0.03 0.44 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_2_back" type="box" pos="0.45 1.025 0.3" size="0.15 0.425 0.3"
            material="shelf"/>
      <geom name="beam_2_back" type="box" pos="0.45 1.025 0.605" size="0.03 0.415 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_3_front" type="box" pos="1.35 -0.35 0.3" size="0.15 0.45 0.3"
            material="shelf"/>
      <geom name="beam_3_front" type="box" pos="1.35 -0.35 0.605" size="0.03 0.44 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>
      <geom name="shelf_3_back" type="box" pos="1.35 1.025 0.3" size="0.15 0.425 0.3"
            material="shelf"/>
      <geom name="beam_3_back" type="box" pos="1.35 1.025 0.605" size="0.03 0.415 0.005"
            material="shelf_beam" contype="0" conaffinity="0"/>

      <!-- Crates (convex meshes, 0.4 m cubes with bevelled edges; they rest on z = 0). -->
      <geom name="crate_dock_left" type="mesh" mesh="crate" pos="-1.72 -0.95 0" euler="0 0 8"
            material="crate"/>
      <geom name="crate_dock_right" type="mesh" mesh="crate" pos="0.9 -0.98 0" euler="0 0 -12"
            material="crate"/>
      <geom name="crate_back" type="mesh" mesh="crate" pos="0.9 1.75 0" material="crate"/>
      <geom name="crate_back_stacked" type="mesh" mesh="crate" pos="0.9 1.75 0.4"
            euler="0 0 30" material="crate"/>
      <!-- Rubble in the back aisle between rows 0 and 1. -->
      <geom name="rubble_aisle" type="mesh" mesh="rock_2" pos="-0.9 1.3 0" material="rubble"/>
    </body>
  </worldbody>
</mujoco>
