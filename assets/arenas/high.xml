<!--
  high: the high-complexity arena of the paper (Fig. 4c). Two barrier rows force detours: the
  lower row (y = -0.75) has three openings, 0.5-0.6 m wide; the upper row (y = 0.3) is open at
  both ends only. Rocks and prisms narrow the corridor between the rows and clutter the goal
  region. Every passage is at least 0.45 m wide (robots are 0.2 m discs), and every goal
  region point is reachable from the spawn region (rule `reachable`).

  Playable area 4 m x 4 m (x, y in [-2, 2]), walled on all four sides.
  Conventions: docs/ARENAS.md. Check with: mh-mujoco check-arena assets/arenas/high.xml
-->
<mujoco model="high">
  <compiler angle="degree" meshdir="../meshes"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.62 0.64 0.66" rgb2="0.54 0.56 0.58"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <mesh name="rock_0" file="rock_0.obj"/>
    <mesh name="rock_2" file="rock_2.obj"/>
    <mesh name="rock_3" file="rock_3.obj"/>
    <mesh name="rock_4" file="rock_4.obj"/>
    <mesh name="rock_5" file="rock_5.obj"/>
    <mesh name="pillar_hex" file="pillar_hex.obj"/>
    <mesh name="prism_tri" file="prism_tri.obj"/>
    <mesh name="wedge" file="wedge.obj"/>
    <material name="rock" rgba="0.55 0.45 0.35 1"/>
    <material name="barrier" rgba="0.75 0.45 0.2 1"/>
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
      <!-- Lower barrier row, y = -0.75: openings at x in [-2, -1.5], [-0.3, 0.3], [1.5, 2]. -->
      <geom name="barrier_low_left" type="box" pos="-0.9 -0.75 0.15" size="0.6 0.05 0.15"
            material="barrier"/>
      <geom name="barrier_low_right" type="box" pos="0.9 -0.75 0.15" size="0.6 0.05 0.15"
            material="barrier"/>
      <!-- Upper barrier row, y = 0.3: open at x in [-2, -0.9] and [0.9, 2]. -->
      <geom name="barrier_high" type="box" pos="0 0.3 0.15" size="0.9 0.05 0.15"
            material="barrier"/>
      <!-- A stub into the goal region splits it into two bays. -->
      <geom name="barrier_stub" type="box" pos="0 0.75 0.15" size="0.05 0.4 0.15"
            material="barrier"/>

      <!-- Corridor between the rows: a pillar faces the middle opening (a T-junction). -->
      <geom name="pillar_corridor" type="mesh" mesh="pillar_hex" pos="0 -0.02 0"
            material="rock"/>
      <geom name="rock_corridor_left" type="mesh" mesh="rock_0" pos="-1.0 -0.5 0"
            material="rock"/>
      <geom name="rock_corridor_right" type="mesh" mesh="rock_4" pos="1.0 -0.47 0"
            euler="0 0 90" material="rock"/>
      <geom name="wedge_corridor_far_left" type="mesh" mesh="wedge" pos="-1.75 -0.05 0"
            euler="0 0 90" material="rock"/>

      <!-- Clutter in the goal region. -->
      <geom name="rock_goal_left" type="mesh" mesh="rock_2" pos="-1.2 1.05 0" material="rock"/>
      <geom name="rock_goal_middle" type="mesh" mesh="rock_3" pos="0.75 1.15 0"
            euler="0 0 40" material="rock"/>
      <geom name="rock_goal_right" type="mesh" mesh="rock_5" pos="1.2 1.6 0" material="rock"/>
      <geom name="prism_goal" type="mesh" mesh="prism_tri" pos="-0.55 1.6 0" euler="0 0 10"
            material="rock"/>
      <geom name="boulder_goal" type="cylinder" pos="1.76 0.6 0.2" size="0.16 0.2"
            material="rock"/>
    </body>
  </worldbody>
</mujoco>
