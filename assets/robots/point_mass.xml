<!-- A planar, damped point mass (MPE-like): slide joints in x and y, a force actuator on each.
     Force mu_0 * u against joint damping 2.5 N s/m gives a top speed of mu_0 / 2.5 m/s (2 m/s, as MPE, at
     the paper's mu_0 = 5) and a 0.4 s time constant. The disc floats 1 cm above the floor, so
     its only contacts are with obstacles, walls and other robots. -->
<mujoco model="point_mass">
  <worldbody>
    <body name="base" pos="0 0 0.06">
      <joint name="slide_x" type="slide" axis="1 0 0" damping="2.5"/>
      <joint name="slide_y" type="slide" axis="0 1 0" damping="2.5"/>
      <geom name="disc" type="cylinder" size="0.1 0.05" mass="1" rgba="0.15 0.35 0.85 1"
            friction="0.3 0.005 0.0001"/>
      <geom name="nose" type="box" size="0.02 0.02 0.01" pos="0 0 0.055" contype="0"
            conaffinity="0" rgba="1 1 1 1" mass="0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl is the force in N; the env writes mu_0 * u with u in [-1, 1]^2 -->
    <motor name="force_x" joint="slide_x" gear="1"/>
    <motor name="force_y" joint="slide_y" gear="1"/>
  </actuator>
</mujoco>
