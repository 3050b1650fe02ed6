<!-- qm simulation scene: the robot (generated robots/aliengo_kinova.xml) on a flat floor.
     Load this file with mj_loadXML; the include is resolved relative to this directory. -->
<mujoco model="qm_scene">
  <include file="aliengo_kinova.xml"/>

  <!-- 1 kHz physics, the control rate. Semi-implicit Euler is enough: the joint damping is
       small and the controllers run at the same rate. Pyramidal friction cones. -->
  <option timestep="0.001" integrator="Euler" cone="pyramidal" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <!-- The floor: contact bit 0 (contype=1 conaffinity=1), robot geoms use contype=2
         conaffinity=1, see robots/README.md. priority="1" makes the floor's friction the one
         used in robot-floor contacts, so the HAL can set the ground friction by editing this
         geom (by name) at load time. -->
    <geom name="floor" type="plane" size="20 20 0.05" pos="0 0 0" contype="1" conaffinity="1"
          condim="3" priority="1" friction="1.0 0.005 0.0001" rgba="0.55 0.6 0.65 1"/>
  </worldbody>
</mujoco>
