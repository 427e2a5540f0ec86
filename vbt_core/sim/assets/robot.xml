<!--
  The fixed part of the scene: a UR5-class arm with a two-finger gripper, a table and the cameras.
  The arm is built from primitive geoms on the published UR5e kinematics (link offsets as in the
  manufacturer's DH table); primitives render several times faster than visual meshes.
  The per-episode part (shirt, distractors, lights) is added by vbt_core/sim/scene.py.

  World frame: origin on the table top under the robot base, +x away from the robot, z up.
-->
<mujoco model="ur5_gripper_table">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <size memory="16M"/>

  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <default>
    <default class="arm">
      <joint damping="20" armature="0.1"/>
      <geom contype="0" conaffinity="0" rgba="0.75 0.77 0.8 1"/>
      <position kp="3000" kv="150" forcerange="-300 300"/>
    </default>
    <default class="finger">
      <joint type="slide" range="0 0.045" damping="5" armature="0.01"/>
      <!-- Pads: high friction, stiff contact; grasping is by contact and friction only. -->
      <geom type="box" contype="1" conaffinity="1" condim="4" friction="1.5 0.02 0.002"
            solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.15 0.15 0.15 1"/>
      <position kp="3000" kv="20" forcerange="-25 25" ctrlrange="0 0.045"/>
    </default>
  </default>

  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.32 0.32 0.34" rgb2="0.28 0.28 0.3"
             width="64" height="64"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="6 6"/>
    <material name="table_mat" rgba="0.72 0.62 0.48 1"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor_mat"
          contype="0" conaffinity="0"/>
    <!-- Table: top surface at z = 0. It collides as a plane: flex-plane contacts are one per
         vertex, about 5x cheaper than flex-box ones. The box under it is only seen. -->
    <geom name="table" type="plane" size="0.55 0.5 0.01" pos="0.45 0 0" material="table_mat"
          friction="0.6 0.005 0.0001"/>
    <geom name="table_top" type="box" size="0.55 0.5 0.025" pos="0.45 0 -0.0255" material="table_mat"
          contype="0" conaffinity="0"/>
    <geom name="table_leg" type="box" size="0.5 0.45 0.36" pos="0.45 0 -0.39" rgba="0.5 0.42 0.32 1"
          contype="0" conaffinity="0"/>

    <camera name="overhead" pos="1.02 0 0.72" xyaxes="0 1 0 -0.72 0 0.52" fovy="42"/>

    <body name="base" pos="0 0 0" childclass="arm">
      <geom type="cylinder" size="0.075 0.045" pos="0 0 0.045"/>
      <body name="shoulder_link" pos="0 0 0.163" gravcomp="1">
        <inertial pos="0 0 0" mass="3.7" diaginertia="0.0103 0.0103 0.0067"/>
        <joint name="shoulder_pan" axis="0 0 1" range="-3.1416 3.1416"/>
        <geom type="cylinder" size="0.06 0.07" rgba="0.2 0.45 0.7 1"/>
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0" gravcomp="1">
          <inertial pos="0 0 0.2125" mass="8.393" diaginertia="0.1339 0.1339 0.0151"/>
          <joint name="shoulder_lift" axis="0 1 0" range="-3.1416 3.1416"/>
          <geom type="capsule" size="0.05" fromto="0 0 0 0 0 0.425"/>
          <body name="forearm_link" pos="0 -0.131 0.425" gravcomp="1">
            <inertial pos="0 0 0.196" mass="2.275" diaginertia="0.0312 0.0312 0.004"/>
            <joint name="elbow" axis="0 1 0" range="-3.1416 3.1416"/>
            <geom type="capsule" size="0.04" fromto="0 0 0 0 0 0.392"/>
            <body name="wrist_1_link" pos="0 0 0.392" quat="1 0 1 0" gravcomp="1">
              <inertial pos="0 0.127 0" mass="1.219" diaginertia="0.0025 0.0025 0.0021"/>
              <joint name="wrist_1" axis="0 1 0" range="-3.1416 3.1416"/>
              <geom type="cylinder" size="0.04 0.05" pos="0 0.08 0" quat="1 1 0 0" rgba="0.2 0.45 0.7 1"/>
              <body name="wrist_2_link" pos="0 0.127 0" gravcomp="1">
                <inertial pos="0 0 0.1" mass="1.219" diaginertia="0.0025 0.0025 0.0021"/>
                <joint name="wrist_2" axis="0 0 1" range="-3.1416 3.1416"/>
                <geom type="cylinder" size="0.04 0.05" pos="0 0 0.08"/>
                <body name="wrist_3_link" pos="0 0 0.1" gravcomp="1">
                  <inertial pos="0 0.077 0" mass="0.19" diaginertia="0.0001 0.0001 0.0001"/>
                  <joint name="wrist_3" axis="0 1 0" range="-3.1416 3.1416"/>
                  <geom type="cylinder" size="0.04 0.02" pos="0 0.08 0" quat="1 1 0 0" rgba="0.2 0.45 0.7 1"/>
                  <!-- Flange frame: z points out of the flange. -->
                  <body name="gripper" pos="0 0.1 0" quat="-1 1 0 0" gravcomp="1">
                    <inertial pos="0 0 0.05" mass="0.8" diaginertia="0.001 0.001 0.001"/>
                    <geom type="box" size="0.035 0.06 0.03" pos="0 0 0.03" rgba="0.25 0.25 0.28 1"/>
                    <camera name="wrist" pos="-0.05 0 0.04" xyaxes="0 1 0 0.923 0 -0.385" fovy="80"/>
                    <body name="finger_left" pos="0 0 0.06" gravcomp="1">
                      <inertial pos="0 0 0.04" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
                      <joint name="finger_left" class="finger" axis="0 -1 0"/>
                      <geom class="finger" name="pad_left" size="0.012 0.004 0.045" pos="0 -0.006 0.045"/>
                    </body>
                    <body name="finger_right" pos="0 0 0.06" gravcomp="1">
                      <inertial pos="0 0 0.04" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
                      <joint name="finger_right" class="finger" axis="0 1 0"/>
                      <geom class="finger" name="pad_right" size="0.012 0.004 0.045" pos="0 0.006 0.045"/>
                    </body>
                    <!-- Tool centre point: between the fingertips, 1 cm up from their ends. -->
                    <site name="tcp" pos="0 0 0.14" size="0.006" rgba="1 0.2 0.2 0.6" group="4"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="arm" name="shoulder_pan" joint="shoulder_pan" ctrlrange="-3.1416 3.1416"/>
    <position class="arm" name="shoulder_lift" joint="shoulder_lift" ctrlrange="-3.1416 3.1416"/>
    <position class="arm" name="elbow" joint="elbow" ctrlrange="-3.1416 3.1416"/>
    <position class="arm" name="wrist_1" joint="wrist_1" ctrlrange="-3.1416 3.1416" kp="1000" kv="50"/>
    <position class="arm" name="wrist_2" joint="wrist_2" ctrlrange="-3.1416 3.1416" kp="1000" kv="50"/>
    <position class="arm" name="wrist_3" joint="wrist_3" ctrlrange="-3.1416 3.1416" kp="1000" kv="50"/>
    <position class="finger" name="finger_left" joint="finger_left"/>
    <position class="finger" name="finger_right" joint="finger_right"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -1.5708 1.5708 -1.5708 -1.5708 0 0.045 0.045"
         ctrl="0 -1.5708 1.5708 -1.5708 -1.5708 0 0.045 0.045"/>
  </keyframe>
</mujoco>
