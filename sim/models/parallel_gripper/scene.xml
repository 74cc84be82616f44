<mujoco model="parallel_gripper scene">
  <!-- The gripper above a floor, with light (for viewing the model alone). -->
  <include file="gripper.xml"/>

  <statistic center="0 0 0.1" extent="0.3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-20"/>
  </visual>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" rgba="0.3 0.35 0.4 1" pos="0 0 -0.2"/>
  </worldbody>
</mujoco>
