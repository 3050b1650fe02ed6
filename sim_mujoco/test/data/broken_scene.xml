<mujoco model="broken">
  <worldbody>
    <body name="base">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1">
    </body>
  </worldbody>
</mujoco>
