<!-- A differential-drive robot: a 0.1 m radius chassis on two driven wheels (real contact with
     the floor) and two frictionless ball casters, front and back. The scene adds the free joint
     when it attaches the robot. Wheel velocity actuators take the wheel speed in rad/s; the env
     maps the planar command u to (forward speed, turn rate) and then to wheel speeds. -->
<mujoco model="diff_drive">
  <default>
    <default class="wheel">
      <geom type="cylinder" size="0.035 0.01" zaxis="0 1 0" friction="1.2 0.01 0.001"
            rgba="0.1 0.1 0.1 1" mass="0.1" condim="3"/>
      <joint type="hinge" axis="0 1 0" damping="0.001" armature="0.002"/>
    </default>
    <default class="caster">
      <geom type="sphere" size="0.0175" condim="1" priority="1" friction="0 0 0" rgba="0.5 0.5 0.5 1"
            mass="0.02"/>
    </default>
  </default>
  <worldbody>
    <!-- origin at the wheel axle, 0.035 m above the floor -->
    <body name="base" pos="0 0 0.035">
      <geom name="ballast" type="box" size="0.05 0.05 0.005" pos="0 0 -0.01" mass="1.5"
            contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
      <geom name="chassis" type="cylinder" size="0.1 0.025" pos="0 0 0.035" mass="0.5"
            rgba="0.15 0.35 0.85 1" friction="0.3 0.005 0.0001"/>
      <geom name="nose" type="box" size="0.03 0.015 0.008" pos="0.06 0 0.065" contype="0"
            conaffinity="0" rgba="1 1 1 1" mass="0"/>
      <geom name="caster_front" class="caster" pos="0.07 0 -0.0175"/>
      <geom name="caster_back" class="caster" pos="-0.07 0 -0.0175"/>
      <body name="wheel_left" pos="0 0.085 0">
        <joint name="wheel_left" class="wheel"/>
        <geom name="wheel_left" class="wheel"/>
      </body>
      <body name="wheel_right" pos="0 -0.085 0">
        <joint name="wheel_right" class="wheel"/>
        <geom name="wheel_right" class="wheel"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="wheel_left" joint="wheel_left" kv="0.3" forcerange="-1.0 1.0"/>
    <velocity name="wheel_right" joint="wheel_right" kv="0.3" forcerange="-1.0 1.0"/>
  </actuator>
</mujoco>
