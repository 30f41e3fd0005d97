<!--
  Unitree Go1, written for cpgrl-jax from the published facts (ROBOTS.md: MuJoCo Menagerie unitree_go1
  and the Go1 URDF). Primitive collision geoms only; the feet are spheres. Joint order per leg:
  abduction (x), hip (y), knee (y). Actuators are plain torque motors: the PD law runs in JAX.
  Collisions are enabled only through the <pair> elements that the scene builder adds
  (feet and trunk against the terrain), so every geom here has contype = conaffinity = 0.
-->
<mujoco model="go1">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="go1">
      <geom contype="0" conaffinity="0" friction="0.8 0.02 0.01"/>
      <joint damping="2" armature="0.01" frictionloss="0.2"/>
      <motor ctrllimited="true"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.863 0.863" damping="1"/>
        <motor ctrlrange="-23.7 23.7"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-0.686 4.501"/>
        <motor ctrlrange="-23.7 23.7"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.818 -0.888"/>
        <motor ctrlrange="-35.55 35.55"/>
      </default>
      <default class="visual">
        <geom group="1" density="0" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" rgba="0.8 0.3 0.3 0.4"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.023" pos="0 0 -0.213" group="3" density="0" rgba="0.2 0.2 0.2 1"
              condim="3" priority="1" friction="0.8 0.02 0.01"/>
      </default>
      <default class="thigh_geom">
        <geom type="capsule" fromto="0 0 0 0 0 -0.213" size="0.0245" group="1" density="0" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="calf_geom">
        <geom type="capsule" fromto="0 0 0 0 0 -0.213" size="0.012" group="1" density="0" rgba="0.3 0.3 0.3 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.445" childclass="go1">
      <freejoint name="root"/>
      <inertial pos="0.0223 0.002 -0.0005" quat="-0.00342 0.7052 0.000107 0.709" mass="5.204"
                diaginertia="0.0716565 0.0630105 0.0168101"/>
      <geom name="trunk_collision" class="collision" type="box" size="0.125 0.04 0.057"/>
      <geom name="trunk_cylinder_left" class="collision" type="cylinder" size="0.058 0.125" pos="0 0.02 0" quat="0.7071068 0 0.7071068 0"/>
      <geom name="trunk_cylinder_right" class="collision" type="cylinder" size="0.058 0.125" pos="0 -0.02 0" quat="0.7071068 0 0.7071068 0"/>
      <geom name="trunk_box" class="visual" type="box" size="0.125 0.055 0.057"/>
      <site name="imu" pos="0 0 0"/>
      <camera name="track" pos="0 -1.5 0.3" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>

      <body name="FL_hip" pos="0.1881 0.04675 0">
        <inertial pos="-0.0049166 0.00762615 -8.865e-05" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="FL_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="FL_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="FL_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="FL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="FR_hip" pos="0.1881 -0.04675 0">
        <inertial pos="-0.0049166 -0.00762615 -8.865e-05" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="FR_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="FR_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="FR_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="FR_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="HL_hip" pos="-0.1881 0.04675 0">
        <inertial pos="0.0049166 0.00762615 -8.865e-05" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="HL_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="HL_thigh" pos="0 0.08 0">
          <inertial pos="-0.00304722 0.019315 -0.0305004" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="HL_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="HL_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
            <joint name="HL_knee" class="knee"/>
            <geom class="calf_geom"/>
            <geom name="HL_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="HR_hip" pos="-0.1881 -0.04675 0">
        <inertial pos="0.0049166 -0.00762615 -8.865e-05" mass="0.68" diaginertia="0.000734064 0.000468438 0.000398719"/>
        <joint name="HR_abduction" class="abduction"/>
        <geom class="visual" type="cylinder" size="0.046 0.02" pos="0 -0.045 0" quat="0.7071068 0.7071068 0 0"/>
        <body name="HR_thigh" pos="0 -0.08 0">
          <inertial pos="-0.00304722 -0.019315 -0.0305004" mass="1.009" diaginertia="0.00478717 0.00460903 0.000709268"/>
          <joint name="HR_hip" class="hip"/>
          <geom class="thigh_geom"/>
          <body name="HR_calf" pos="0 0 -0.213">
            <inertial pos="0.00429862 0.000976676 -0.146197" mass="0.195862" diaginertia="0.00149767 0.00148468 3.58427e-05"/>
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
