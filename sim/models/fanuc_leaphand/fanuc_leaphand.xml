<mujoco model="fanuc_leaphand">
  <!--
    FANUC LR Mate 200iD (6 DoF) with a LEAP Hand on its flange and a GelSight Mini on the index
    and thumb tips. Model only (no floor, no light): scene.xml includes it.

    Kinematics: every body's pos is the origin xyz of the corresponding joint of
    ../shared/reference/fanuc_leaphand.urdf, copied verbatim, and its quat is that joint's rpy
    converted exactly (R = Rz(yaw) Ry(pitch) Rx(roll); quats rather than euler because pinocchio's
    MJCF parser reads eulerseq differently from MuJoCo); joint axes and limits are the URDF's. The two fixed URDF joints link6_to_ee and ee_to_palm are
    composed into the pose of the body "palm" (exact: a signed permutation). Geometry is our own,
    made of primitives (the URDF meshes are not used). Names, frames, units, gains and every
    detail that differs from the URDF are documented in README.md next to this file.

    14 DoF: joint_1..joint_6 (arm), "1","0","2","3" (index), "12".."15" (thumb). The middle and
    ring fingers are bodies without joints, at their zero pose.
  -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="discrete"/>

  <default>
    <default class="fanuc_leaphand">
      <geom condim="3" friction="0.8 0.02 0.001"/>
      <site group="4" size="0.002" rgba="1 0 0 1"/>

      <!-- Arm joints: stiff position servo (see README "Actuation"). -->
      <default class="arm">
        <joint damping="0" armature="1.0"/>
        <position kp="100000" kv="2000" inheritrange="1"/>
        <default class="arm_wrist">
          <joint armature="0.1"/>
          <position kp="20000" kv="200"/>
        </default>
      </default>

      <!-- LEAP Hand joints: Dynamixel XC330-M288-T in current-based position mode with zero
           integral gain: tau = kp (q_d - q) - kv qdot, |tau| <= forcerange.
           The hardware driver's settings (routing/hand_servo.py: P 600, D 200, Goal Current
           350 mA): kp = HAND_KP_PER_JOINT_NM_PER_RAD, kv = HAND_KV_PER_JOINT_NM_S_PER_RAD,
           forcerange = HAND_TORQUE_LIMIT_NM in sim/robot.py (a test checks they agree); the
           side-to-side joint "0" has P and D x0.75 (class hand_side). The joints'
           actuatorfrcrange repeats the limit so that pinocchio reads it as effortLimit. -->
      <default class="hand">
        <joint damping="0" armature="0.0004" frictionloss="0" actuatorfrcrange="-0.182 0.182"/>
        <position kp="1.589003" kv="0.08" forcerange="-0.182 0.182" inheritrange="1"/>
        <default class="hand_side">
          <position kp="1.191752" kv="0.06"/>
        </default>
      </default>

      <!-- Geometry classes. Collision bits: robot links contype=2/conaffinity=1 (they touch the
           world, the table and the cable, never each other); gels contype=4/conaffinity=5 (they
           touch the world, the cable and each other, but no other robot link). -->
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
        <default class="arm_visual">
          <geom rgba="0.95 0.8 0.1 1"/>
        </default>
        <default class="hand_visual">
          <geom rgba="0.15 0.15 0.15 1"/>
        </default>
        <default class="sensor_visual">
          <geom rgba="0.55 0.55 0.6 1"/>
        </default>
      </default>
      <default class="collision">
        <geom contype="2" conaffinity="1" group="3" density="0" rgba="0.4 0.6 0.9 0.5"/>
        <default class="arm_collision"/>
        <default class="hand_collision"/>
      </default>
      <!-- GelSight Mini elastomer. Contact parameters are tuned by the cable/contact work. -->
      <default class="gel">
        <geom type="box" size="0.00715 0.0093 0.0015" pos="0 0 -0.0015" contype="4" conaffinity="5"
              group="1" density="0" condim="3" friction="1.0 0.005 0.0001" rgba="0.9 0.9 0.95 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Robot base: world origin, z up. -->
    <body name="base" childclass="fanuc_leaphand">
      <inertial pos="0 0 0.1" mass="5" diaginertia="0.03 0.03 0.02"/>
      <geom class="arm_visual" type="cylinder" size="0.095" fromto="0 0 0 0 0 0.2"/>
      <geom class="arm_collision" type="cylinder" size="0.095" fromto="0 0 0 0 0 0.2"/>

      <body name="link_1" pos="0.000 0.000 0.330" quat="1 0 0 0" gravcomp="1">
        <inertial pos="0.0185909590000000 0.0033700950000000 -0.0770907100000000"
                  quat="0.7071067811865476 -0.7071067811865475 0 0" mass="2.39847"
                  diaginertia="0.023317972863 0.019377617871 0.013914152634"/>
        <joint name="joint_1" class="arm" axis="0 0 1" actuatorfrcrange="-224.147 224.147"
               range="-3.1415926535897931 3.1415926535897931"/>
        <geom class="arm_visual" type="cylinder" size="0.085" fromto="0 0 -0.13 0 0 -0.05"/>
        <geom class="arm_collision" type="cylinder" size="0.085" fromto="0 0 -0.13 0 0 -0.05"/>
        <geom class="arm_visual" type="box" pos="0.03 0 -0.04" size="0.075 0.075 0.04"/>
        <geom class="arm_collision" type="box" pos="0.03 0 -0.04" size="0.075 0.075 0.04"/>
        <geom class="arm_visual" type="cylinder" size="0.07" fromto="0.05 -0.085 0 0.05 0.085 0"/>
        <geom class="arm_collision" type="cylinder" size="0.07" fromto="0.05 -0.085 0 0.05 0.085 0"/>

        <body name="link_2" pos="0.050 0.000 0.000" quat="0.7071067811865476 -0.7071067811865475 0 0" gravcomp="1">
          <inertial pos="-0.0071079890000000 -0.1326139250000000 0.0247800790000000"
                    quat="0 0.7071067811865476 -0.7071067811865475 0" mass="7.801869"
                    diaginertia="0.032897173905 0.207036579327 0.188399193896"/>
          <joint name="joint_2" class="arm" axis="0 0 1" actuatorfrcrange="-236.676 236.676"
                 range="-3.1415926535897931 3.1415926535897931"/>
          <geom class="arm_visual" type="capsule" size="0.055" fromto="0 -0.04 0 0 -0.4 0"/>
          <geom class="arm_collision" type="capsule" size="0.055" fromto="0 -0.04 0 0 -0.4 0"/>

          <body name="link_3" pos="0.000 -0.440 0.000" quat="0 0.7071067811865476 -0.7071067811865475 0"
                gravcomp="1">
            <inertial pos="0.0057931330000000 -0.0059066300000000 -0.0207324280000000"
                      quat="0.7071067811865476 -0.7071067811865475 0 0" mass="2.984721"
                      diaginertia="0.008101947424 0.006869708266 0.007981851348"/>
            <joint name="joint_3" class="arm" axis="0 0 1" actuatorfrcrange="-94.924 94.924"
                   range="-3.1415926535897931 3.1415926535897931"/>
            <geom class="arm_visual" type="cylinder" size="0.06" fromto="0 0 0.075 0 0 -0.075"/>
            <geom class="arm_collision" type="cylinder" size="0.06" fromto="0 0 0.075 0 0 -0.075"/>
            <geom class="arm_visual" type="box" pos="0.035 -0.035 0" size="0.05 0.06 0.055"/>
            <geom class="arm_collision" type="box" pos="0.035 -0.035 0" size="0.05 0.06 0.055"/>

            <body name="link_4" pos="0.035 0.000 0.000" quat="0.7071067811865476 -0.7071067811865475 0 0" gravcomp="1">
              <inertial pos="-0.0002457140000000 0.0028224150000000 -0.2060611280000000"
                        quat="0.7071067811865476 0.7071067811865475 0 0" mass="4.144178"
                        diaginertia="0.052910105926 0.005704618963 0.053150971445"/>
              <joint name="joint_4" class="arm_wrist" axis="0 0 1" actuatorfrcrange="-23.900 23.900"
                     range="-3.1415926535897931 3.1415926535897931"/>
              <geom class="arm_visual" type="capsule" size="0.042" fromto="0 0 -0.11 0 0 -0.38"/>
              <geom class="arm_collision" type="capsule" size="0.042" fromto="0 0 -0.11 0 0 -0.38"/>

              <body name="link_5" pos="0.000 0.000 -0.420" quat="0.7071067811865476 0.7071067811865475 0 0" gravcomp="1">
                <inertial pos="0.0000480440000000 -0.0273839680000000 -0.0044381510000000"
                          quat="0.7071067811865476 -0.7071067811865475 0 0" mass="1.87042"
                          diaginertia="0.00247955645 0.002437545307 0.001200343197"/>
                <joint name="joint_5" class="arm_wrist" axis="0 0 1" actuatorfrcrange="-13.817 13.817"
                       range="-3.1415926535897931 3.1415926535897931"/>
                <geom class="arm_visual" type="cylinder" size="0.038" fromto="0 0 0.042 0 0 -0.042"/>
                <geom class="arm_collision" type="cylinder" size="0.038" fromto="0 0 0.042 0 0 -0.042"/>
                <geom class="arm_visual" type="capsule" size="0.034" fromto="0 0 0 0 -0.06 0"/>
                <geom class="arm_collision" type="capsule" size="0.034" fromto="0 0 0 0 -0.06 0"/>

                <body name="link_6" pos="0 -0.08 0.0" quat="0.7071067811865476 0 0.7071067811865475 0" gravcomp="1">
                  <!-- URDF: 0.81 kg at (0 0 0.04) with 0.1 kg m^2; replaced by a 0.81 kg cylinder
                       (r 32 mm, 78 mm long) on the flange axis (README "Masses"). -->
                  <inertial pos="0 -0.024 0" mass="0.81" diaginertia="0.00062 0.00041 0.00062"/>
                  <joint name="joint_6" class="arm_wrist" axis="0 1 0" actuatorfrcrange="-6.861 6.861"
                         range="-3.1415926535897931 3.1415926535897931"/>
                  <geom class="arm_visual" type="cylinder" size="0.032" fromto="0 0.015 0 0 -0.063 0"/>
                  <geom class="arm_collision" type="cylinder" size="0.032" fromto="0 0.015 0 0 -0.063 0"/>
                  <!-- URDF frame end_effector (tool flange, after link6_to_ee). -->
                  <site name="end_effector" pos="0 -0.063 0" quat="0.7071067811865476 0.7071067811865475 0 0"/>

                  <!-- LEAP Hand palm = URDF palm_lower (link6_to_ee then ee_to_palm, composed). -->
                  <body name="palm" pos="0.025 -0.078 0.060" quat="0.5 -0.5 -0.5 -0.5">
                    <inertial pos="-0.045 -0.022 -0.012" mass="0.237"
                              diaginertia="0.000354094 0.000260915 0.000529257"/>
                    <!-- Hand frame H. -->
                    <site name="palm_lower" pos="0 0 0"/>
                    <geom class="hand_visual" type="box" pos="-0.045 -0.022 -0.012" size="0.052 0.062 0.022"/>
                    <geom class="hand_collision" type="box" pos="-0.045 -0.022 -0.012" size="0.052 0.062 0.022"/>
                    <!-- adapter plate between flange (z = +0.015) and the back of the palm -->
                    <geom class="sensor_visual" type="cylinder" size="0.03 0.0025" pos="-0.06 -0.025 0.0125"/>

                    <!-- ===== index finger (finger0): joints 1 (mcp flex), 0 (abduction), 2 (pip), 3 (dip) -->
                    <body name="mcp_joint" gravcomp="1" pos="-0.0070952496528625457958 0.023057756134899472233 -0.01872240357846021927"
                          quat="0.5000000000000009 0.5000000000000001 0.4999999999999999 -0.49999999999999906">
                      <inertial pos="-0.006 0.03 0.0145" mass="0.044" diaginertia="1.1499e-05 7.796e-06 1.4759e-05"/>
                      <joint name="1" class="hand" axis="0 0 -1" range="-0.314 2.23"/>
                      <geom class="hand_visual" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <geom class="hand_collision" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <body name="pip" gravcomp="1" pos="-0.012200000000000007713 0.038099999999999994982 0.014500000000000000736"
                            quat="0.5000000000000009 -0.5000000000000003 -0.49999999999999967 0.49999999999999917">
                        <inertial pos="0.0075 0 -0.006" mass="0.032" diaginertia="4.798e-06 2.862e-06 4.234e-06"/>
                        <joint name="0" class="hand" axis="0 0 -1" range="-1.047 1.047"/>
                        <geom class="hand_visual" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <geom class="hand_collision" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <body name="dip" gravcomp="1" pos="0.01499999999999996822 0.014299999999999904801 -0.012999999999999824196"
                              quat="0.5000000000000002 0.49999999999999983 -0.5000000000000001 0.4999999999999998">
                          <inertial pos="0 -0.018 0.0145" mass="0.037" diaginertia="5.542e-06 5.727e-06 6.682e-06"/>
                          <joint name="2" class="hand" axis="0 0 -1" range="-0.506 1.885"/>
                          <geom class="hand_visual" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <geom class="hand_collision" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <body name="fingertip" gravcomp="1" pos="-4.0880582495572692636e-09 -0.036100004210367367397 0.00020000000000007858714"
                                quat="1 0 0 0">
                            <!-- fingertip (16 g, URDF) + GelSight Mini (30 g) -->
                            <inertial pos="-0.006 -0.036 0.0145" mass="0.046" diaginertia="1.6e-05 5.2e-06 1.5e-05"/>
                            <joint name="3" class="hand" axis="0 0 -1" range="-0.366 2.042"/>
                            <geom class="sensor_visual" type="box" pos="-0.0035 -0.033 0.0145" size="0.0135 0.029 0.0125"/>
                            <geom class="hand_collision" type="box" pos="-0.0035 -0.033 0.0145" size="0.0135 0.029 0.0125"/>
                            <!-- GelSight frame, sensor 0: z = outward gel normal, gel at z <= 0. -->
                            <site name="finger0_tip_center" pos="-0.020 -0.0425 0.0145" quat="0.7071067811865476 0 -0.7071067811865475 0"/>
                            <geom name="index_gel" class="gel" pos="-0.0185 -0.0425 0.0145" quat="0.7071067811865476 0 -0.7071067811865475 0"/>
                          </body>
                        </body>
                      </body>
                    </body>

                    <!-- ===== middle finger (finger1): fixed at its zero pose (URDF joints 5, 4, 6, 7 locked at 0) -->
                    <body name="mcp_joint_2" pos="-0.0070952496528625388569 -0.022392243865100525113 -0.018722403578460229678"
                          quat="0.5000000000000001 0.5 0.5 -0.4999999999999999">
                      <inertial pos="-0.006 0.03 0.0145" mass="0.044" diaginertia="1.1499e-05 7.796e-06 1.4759e-05"/>
                      <geom class="hand_visual" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <geom class="hand_collision" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <body name="pip_2" pos="-0.012200000000000019856 0.038099999999999981104 0.01450000000000000594"
                            quat="0.5000000000000009 -0.5000000000000003 -0.49999999999999967 0.49999999999999917">
                        <inertial pos="0.0075 0 -0.006" mass="0.032" diaginertia="4.798e-06 2.862e-06 4.234e-06"/>
                        <geom class="hand_visual" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <geom class="hand_collision" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <body name="dip_2" pos="0.014999999999999975159 0.014300000000000000211 -0.013000000000000018485"
                              quat="0.5000000000000002 0.49999999999999983 -0.5000000000000001 0.4999999999999998">
                          <inertial pos="0 -0.018 0.0145" mass="0.037" diaginertia="5.542e-06 5.727e-06 6.682e-06"/>
                          <geom class="hand_visual" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <geom class="hand_collision" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <body name="fingertip_2" pos="1.0061396160665481148e-16 -0.036099999999999854428 0.00020000000000007858714"
                                quat="1 0 0 0">
                            <inertial pos="0 -0.025 0.0145" mass="0.016" diaginertia="3.368e-06 1.556e-06 2.863e-06"/>
                            <geom class="hand_visual" type="capsule" size="0.01" fromto="0 -0.008 0.0145 0 -0.033 0.0145"/>
                            <geom class="hand_collision" type="capsule" size="0.01" fromto="0 -0.008 0.0145 0 -0.033 0.0145"/>
                          </body>
                        </body>
                      </body>
                    </body>

                    <!-- ===== ring finger (finger2): fixed at its zero pose (URDF joints 9, 8, 10, 11 locked at 0) -->
                    <body name="mcp_joint_3" pos="-0.0070952454426398371343 -0.067842243865100515521 -0.018722407666402932774"
                          quat="0.5000000000000009 0.5000000000000001 0.4999999999999999 -0.49999999999999906">
                      <inertial pos="-0.006 0.03 0.0145" mass="0.044" diaginertia="1.1499e-05 7.796e-06 1.4759e-05"/>
                      <geom class="hand_visual" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <geom class="hand_collision" type="box" pos="-0.006 0.03 0.0145" size="0.013 0.017 0.0105"/>
                      <body name="pip_3" pos="-0.012200000000000004244 0.038100000000000001921 0.014499999999999999001"
                            quat="0.5000000000000009 -0.5000000000000003 -0.49999999999999967 0.49999999999999917">
                        <inertial pos="0.0075 0 -0.006" mass="0.032" diaginertia="4.798e-06 2.862e-06 4.234e-06"/>
                        <geom class="hand_visual" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <geom class="hand_collision" type="box" pos="0.0075 0 -0.006" size="0.011 0.012 0.011"/>
                        <body name="dip_3" pos="0.014999999999999971689 0.014299999999999951639 -0.012999999999999959505"
                              quat="0.5000000000000002 0.49999999999999983 -0.5000000000000001 0.4999999999999998">
                          <inertial pos="0 -0.018 0.0145" mass="0.037" diaginertia="5.542e-06 5.727e-06 6.682e-06"/>
                          <geom class="hand_visual" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <geom class="hand_collision" type="box" pos="0 -0.018 0.0145" size="0.012 0.022 0.012"/>
                          <body name="fingertip_3" pos="9.7144514654701197287e-17 -0.036099999999999868305 0.00020000000000007511769"
                                quat="1 0 0 0">
                            <inertial pos="0 -0.025 0.0145" mass="0.016" diaginertia="3.368e-06 1.556e-06 2.863e-06"/>
                            <geom class="hand_visual" type="capsule" size="0.01" fromto="0 -0.008 0.0145 0 -0.033 0.0145"/>
                            <geom class="hand_collision" type="capsule" size="0.01" fromto="0 -0.008 0.0145 0 -0.033 0.0145"/>
                          </body>
                        </body>
                      </body>
                    </body>

                    <!-- ===== thumb: joints 12, 13, 14, 15 -->
                    <body name="pip_4" gravcomp="1" pos="-0.069395249652862533996 -0.0012422438651005258004 -0.021622403578460215601"
                          quat="0.7071067811865479 0 0.7071067811865472 0">
                      <inertial pos="0 0.007 -0.008" mass="0.032" diaginertia="4.798e-06 2.862e-06 4.234e-06"/>
                      <joint name="12" class="hand" axis="0 0 -1" range="-0.349 2.094"/>
                      <geom class="hand_visual" type="box" pos="0 0.007 -0.008" size="0.012 0.012 0.012"/>
                      <geom class="hand_collision" type="box" pos="0 0.007 -0.008" size="0.012 0.012 0.012"/>
                      <body name="thumb_pip" gravcomp="1" pos="-2.7755575615628913511e-17 0.014300000000000005415 -0.013000000000000011546"
                            quat="0.5000000000000002 0.49999999999999983 -0.5000000000000001 0.4999999999999998">
                        <inertial pos="0 0.007 -0.009" mass="0.003" diaginertia="5.93e-07 5.49e-07 2.24e-07"/>
                        <joint name="13" class="hand" axis="0 0 -1" range="-0.47 2.443"/>
                        <geom class="hand_visual" type="box" pos="0 0.007 -0.009" size="0.008 0.009 0.008"/>
                        <geom class="hand_collision" type="box" pos="0 0.007 -0.009" size="0.008 0.009 0.008"/>
                        <body name="thumb_dip" gravcomp="1" pos="0 0.014499999999999966041 -0.017000000000000053263"
                              quat="0.7071067811865476 -0.7071067811865475 0 0">
                          <inertial pos="0 0.024 -0.0145" mass="0.038" diaginertia="8.474e-06 3.841e-06 7.679e-06"/>
                          <joint name="14" class="hand" axis="0 0 -1" range="-1.20 1.90"/>
                          <geom class="hand_visual" type="box" pos="0 0.024 -0.0145" size="0.012 0.026 0.0125"/>
                          <geom class="hand_collision" type="box" pos="0 0.024 -0.0145" size="0.012 0.026 0.0125"/>
                          <body name="thumb_fingertip" gravcomp="1" pos="-1.249000902703301108e-16 0.046599999999999863753 0.00019999999999997710581"
                                quat="0 0 0 1.0">
                            <!-- thumb fingertip (49 g, URDF) + GelSight Mini (30 g) -->
                            <inertial pos="-0.006 -0.042 -0.0145" mass="0.079" diaginertia="3.4e-05 8.9e-06 3.2e-05"/>
                            <joint name="15" class="hand" axis="0 0 -1" range="-1.34 1.88"/>
                            <geom class="sensor_visual" type="box" pos="-0.0035 -0.0415 -0.0145" size="0.0135 0.0335 0.0125"/>
                            <geom class="hand_collision" type="box" pos="-0.0035 -0.0415 -0.0145" size="0.0135 0.0335 0.0125"/>
                            <!-- GelSight frame, sensor 1: z = outward gel normal, gel at z <= 0. -->
                            <site name="thumb_tip_center" pos="-0.020 -0.055 -0.0145" quat="0.7071067811865476 0 -0.7071067811865475 0"/>
                            <geom name="thumb_gel" class="gel" pos="-0.0185 -0.055 -0.0145" quat="0.7071067811865476 0 -0.7071067811865475 0"/>
                          </body>
                        </body>
                      </body>
                    </body>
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
    <position name="act_joint_1" joint="joint_1" class="arm" forcerange="-224.147 224.147"/>
    <position name="act_joint_2" joint="joint_2" class="arm" forcerange="-236.676 236.676"/>
    <position name="act_joint_3" joint="joint_3" class="arm" forcerange="-94.924 94.924"/>
    <position name="act_joint_4" joint="joint_4" class="arm_wrist" forcerange="-23.900 23.900"/>
    <position name="act_joint_5" joint="joint_5" class="arm_wrist" forcerange="-13.817 13.817"/>
    <position name="act_joint_6" joint="joint_6" class="arm_wrist" forcerange="-6.861 6.861"/>
    <position name="act_1" joint="1" class="hand"/>
    <position name="act_0" joint="0" class="hand_side"/>
    <position name="act_2" joint="2" class="hand"/>
    <position name="act_3" joint="3" class="hand"/>
    <position name="act_12" joint="12" class="hand"/>
    <position name="act_13" joint="13" class="hand"/>
    <position name="act_14" joint="14" class="hand"/>
    <position name="act_15" joint="15" class="hand"/>
  </actuator>

  <keyframe>
    <!-- The paper's initial configuration (arm, index 1,0,2,3, thumb 12..15), targets = positions. -->
    <key name="home"
         qpos="0 0 0 0 -1.5707963267948966 0  1.8714565 0.11044662 -0.48933986 0.15493207  1.57079637 0.00460194 0.61359233 -0.6304661"
         ctrl="0 0 0 0 -1.5707963267948966 0  1.8714565 0.11044662 -0.48933986 0.15493207  1.57079637 0.00460194 0.61359233 -0.6304661"/>
  </keyframe>
</mujoco>
