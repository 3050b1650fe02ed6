<!-- Not the robot: a valid MJCF without the stack's joints, for RobotModel's error test. -->
<mujoco model="pendulum">
  <worldbody>
    <body name="link">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
    </body>
  </worldbody>
</mujoco>
