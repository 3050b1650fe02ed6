<!-- qm identification scene: the robot hung up by its trunk, feet in the air, so that no contact
     force enters the joint-space dynamics an identification fits (docs/identification.md).
     The trunk is welded to the static body "hook" at 1.0 m: the weld's constraint force acts on
     the floating base's six dofs only (the trunk body depends on nothing else), so the joint
     rows of M vdot + n = tau hold with the base at rest. Start the sim with the trunk at the
     hook (config/identification/hal_sim_identify.toml: sim.base_position = [0, 0, 1.0]).
     solref 0.002 (twice the timestep, MuJoCo's stiffest stable choice) keeps the trunk within
     micrometres while the legs and the arm swing. The floor stays (the simulator needs a geom
     named "floor"); the feet hang ~0.45 m above it. -->
<mujoco model="qm_scene_identify">
  <include file="aliengo_kinova.xml"/>

  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="20 20 0.05" pos="0 0 0" contype="1" conaffinity="1"
          condim="3" priority="1" friction="1.0 0.005 0.0001" rgba="0.55 0.6 0.65 1"/>
    <body name="hook" pos="0 0 1.0"/>
  </worldbody>

  <equality>
    <weld name="hang" body1="base" body2="hook" relpose="0 0 0 1 0 0 0" solref="0.002 1"/>
  </equality>
</mujoco>
