<!--
  Unitree A1, written for cpgrl-jax from the published facts (ROBOTS.md: MuJoCo Menagerie unitree_a1
  and the A1 URDF). Primitive collision geoms only; the feet are spheres. Joint order per leg:
  abduction (x), hip (y), knee (y). Actuators are plain torque motors: the PD law runs in JAX.
  Collisions are enabled only through the <pair> elements that the scene builder adds
  (feet and trunk against the terrain), so every geom here has contype = conaffinity = 0.
-->
<mujoco model="a1">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="a1">
      <geom contype="0" conaffinity="0" friction="0.8 0.02 0.01"/>
      <joint damping="2" armature="0.01" frictionloss="0.2"/>
      <motor ctrllimited="true"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.802851 0.802851" damping="1"/>
        <motor ctrlrange="-33.5 33.5"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-1.0472 4.18879"/>
        <motor ctrlrange="-33.5 33.5"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.69653 -0.916298"/>
        <motor ctrlrange="-33.5 33.5"/>
      </default>
      <default class="visual">
        <geom group="1" density="0" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" rgba="0.8 0.3 0.3 0.4"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" pos="0 0 -0.2" group="3" density="0" rgba="0.2 0.2 0.2 1"
              condim="3" priority="1" friction="0.8 0.02 0.01"/>
      </default>
      <default class="thigh_geom">
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.0245" group="1" density="0" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="calf_geom">
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" group="1" density="0" rgba="0.3 0.3 0.3 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.43" childclass="a1">
      <freejoint name="root"/>
      <inertial pos="0 0.0041 -0.0005" mass="4.713"
                fullinertia="0.0158533 0.0377999 0.0456542 -3.66e-05 -6.11e-05 -2.75e-05"/>
      <geom name="trunk_collision" class="collision" type="box" size="0.1335 0.066 0.057"/>
      <geom name="trunk_cylinder_left" class="collision" type="cylinder" size="0.05 0.1335" pos="0 0.02 0" quat="0.7071068 0 0.7071068 0"/>
      <geom name="trunk_cylinder_right" class="collision" type="cylinder" size="0.05 0.1335" pos="0 -0.02 0" quat="0.7071068 0 0.7071068 0"/>
      <geom name="trunk_box" class="visual" type="box" size="0.125 0.055 0.057"/>
      <site name="imu" pos="0 0 0"/>
      <camera name="track" pos="0 -1.5 0.3" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>

      <body name="FL_hip" pos="0.183 0.047 0">
        <inertial pos="-0.003311 0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="FL_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="FL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="FL_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="FL_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="FL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="FR_hip" pos="0.183 -0.047 0">
        <inertial pos="-0.003311 -0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="FR_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="FR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="FR_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="FR_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="FR_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="HL_hip" pos="-0.183 0.047 0">
        <inertial pos="0.003311 0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="HL_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="HL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="HL_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="HL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="HL_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="HL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="HR_hip" pos="-0.183 -0.047 0">
        <inertial pos="0.003311 -0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="HR_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="HR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="HR_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="HR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="HR_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="HR_foot" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FL_abduction" joint="FL_abduction" class="abduction"/>
    <motor name="FL_hip" joint="FL_hip" class="hip"/>
    <motor name="FL_knee" joint="FL_knee" class="knee"/>
    <motor name="FR_abduction" joint="FR_abduction" class="abduction"/>
    <motor name="FR_hip" joint="FR_hip" class="hip"/>
    <motor name="FR_knee" joint="FR_knee" class="knee"/>
    <motor name="HL_abduction" joint="HL_abduction" class="abduction"/>
    <motor name="HL_hip" joint="HL_hip" class="hip"/>
    <motor name="HL_knee" joint="HL_knee" class="knee"/>
    <motor name="HR_abduction" joint="HR_abduction" class="abduction"/>
    <motor name="HR_hip" joint="HR_hip" class="hip"/>
    <motor name="HR_knee" joint="HR_knee" class="knee"/>
  </actuator>
</mujoco>
