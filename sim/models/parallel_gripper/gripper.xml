<mujoco model="parallel_gripper">
  <!--
    A 1-DoF parallel jaw gripper (WSG-50-like) with a GelSight Mini pad on each jaw, on a free
    6-DoF base that a mocap weld drives kinematically (an ideal arm). Model only: scene.xml adds
    a floor and a light; sim/parallel_gripper.py merges it into the cable/table scene.

    Gripper frame G (body "gripper_base", site "gripper_tcp"): origin at the grasp centre (the
    midpoint between the two gel surfaces at the gel centres), z along the fingers towards the
    fingertips, y the jaw closing axis (left jaw at +y), x = y cross z. The cable runs along x.

    Jaws: two slide joints "finger_left"/"finger_right", q = closure from fully open (m, >= 0):
    each gel surface is at |y| = 0.040 - q (80 mm opening at q = 0, 1 mm at the closed limit).
    The equality "finger_sync" keeps q_left = q_right (the WSG-50's belt drive). The force
    actuator "grip" acts on the tendon q_left + q_right: ctrl = F applies F to each jaw, so each
    gel presses with F newtons on what it holds (ctrl < 0 opens). ctrlrange 80 N: the WSG-50's
    peak grip force.

    Sensor frames (sites "pad_left_center" = tactile 0, "pad_right_center" = tactile 1) follow
    the project's GelSight convention: z the outward gel normal (towards the other jaw), gel at
    z <= 0, y along the finger (from the fingertip towards the palm), x = y cross z.
    The gel geoms repeat the hand model's class "gel" (sim/models/fanuc_leaphand) exactly:
    same size, contact bits, condim, friction; tests/sim/test_parallel_gripper.py checks it.
  -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="discrete"/>

  <default>
    <default class="parallel_gripper">
      <geom condim="3" friction="0.8 0.02 0.001"/>
      <site group="4" size="0.002" rgba="1 0 0 1"/>
      <default class="pg_finger">
        <joint type="slide" range="0 0.0395" damping="4" armature="0.02"/>
      </default>
      <default class="pg_visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.22 0.22 0.25 1"/>
      </default>
      <default class="pg_collision">
        <geom contype="2" conaffinity="1" group="3" density="0" rgba="0.4 0.6 0.9 0.5"/>
      </default>
      <default class="gel">
        <geom type="box" size="0.00715 0.0093 0.0015" pos="0 0 -0.0015" contype="4" conaffinity="5"
              group="1" density="0" condim="3" friction="1.0 0.005 0.0001" rgba="0.9 0.9 0.95 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- The ideal arm: the mocap body that the base is welded to. -->
    <body name="gripper_target" mocap="true">
      <site name="gripper_target" size="0.003" rgba="0 1 0 0.3" group="4"/>
    </body>

    <body name="gripper_base" childclass="parallel_gripper" gravcomp="1">
      <freejoint name="gripper_free"/>
      <inertial pos="0 0 -0.09" mass="1.0" diaginertia="0.002 0.002 0.001"/>
      <site name="gripper_tcp"/>
      <!-- palm (the WSG-50 body), 20 mm behind the fingers' roots -->
      <geom name="palm_visual" class="pg_visual" type="box" size="0.020 0.070 0.020" pos="0 0 -0.092"/>
      <geom name="palm_collision" class="pg_collision" type="box" size="0.020 0.070 0.020" pos="0 0 -0.092"/>

      <body name="finger_left" pos="0 0.040 0" gravcomp="1">
        <joint name="finger_left" class="pg_finger" axis="0 -1 0"/>
        <inertial pos="0 0.008 -0.03" mass="0.05" diaginertia="2e-5 2e-5 5e-6"/>
        <!-- finger behind the gel: 8 mm thick (y), 20 mm wide (x), root at z = -0.072 -->
        <geom name="finger_left_visual" class="pg_visual" type="box" size="0.010 0.004 0.041" pos="0 0.007 -0.030"/>
        <geom name="finger_left_collision" class="pg_collision" type="box" size="0.010 0.004 0.041" pos="0 0.007 -0.030"/>
        <site name="pad_left_center" quat="0 0 0.7071067811865476 -0.7071067811865476"/>
        <geom name="pad_left_gel" class="gel" pos="0 0.0015 0" quat="0 0 0.7071067811865476 -0.7071067811865476"/>
      </body>

      <body name="finger_right" pos="0 -0.040 0" gravcomp="1">
        <joint name="finger_right" class="pg_finger" axis="0 1 0"/>
        <inertial pos="0 -0.008 -0.03" mass="0.05" diaginertia="2e-5 2e-5 5e-6"/>
        <geom name="finger_right_visual" class="pg_visual" type="box" size="0.010 0.004 0.041" pos="0 -0.007 -0.030"/>
        <geom name="finger_right_collision" class="pg_collision" type="box" size="0.010 0.004 0.041" pos="0 -0.007 -0.030"/>
        <site name="pad_right_center" quat="0.7071067811865476 -0.7071067811865476 0 0"/>
        <geom name="pad_right_gel" class="gel" pos="0 -0.0015 0" quat="0.7071067811865476 -0.7071067811865476 0 0"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="grip">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <weld name="gripper_mount" body1="gripper_target" body2="gripper_base" solref="0.004 1"/>
    <joint name="finger_sync" joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <motor name="grip" tendon="grip" ctrlrange="-80 80"/>
  </actuator>
</mujoco>
