<!-- qm simulation scene: the robot (generated robots/aliengo_kinova.xml) on a flat floor.
     Load this file with mj_loadXML; the include is resolved relative to this directory. -->
<mujoco model="qm_scene">
  <include file="aliengo_kinova.xml"/>

  <!-- 1 kHz physics, the control rate. Semi-implicit Euler is enough: the joint damping is
       small and the controllers run at the same rate.
       Elliptic friction cones with impratio 100: MuJoCo's soft contacts let a foot creep under a
       steady tangential force well inside the cone. With pyramidal cones a standing robot's feet
       crept 67-90 mm during a 50 N push at |f_x| / f_z = 0.25 on a mu = 1 floor (noslip
       iterations did not help); with these settings the feet move 0.7-2.1 mm in the same
       pushes (measured: `./qm experiment ee_push`, `trunk_push_stance`). -->
  <option timestep="0.001" integrator="Euler" cone="elliptic" impratio="100" gravity="0 0 -9.81"/>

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
