<!-- The glass bottle of glass-bottle.toml as a user's MJCF shape (docs/physics.md): metres, origin
     at the grasp point, z up. Body 65 mm across, 120 mm tall, grasped 20 mm below its middle;
     a neck above. The world rescales the masses to the objects file's mass_kg. -->
<mujoco model="glass-bottle">
  <worldbody>
    <body name="object">
      <geom name="body" type="cylinder" pos="0 0 0.02" size="0.0325 0.06" mass="0.3"/>
      <geom name="shoulder" type="cylinder" pos="0 0 0.095" size="0.02 0.015" mass="0.03"/>
      <geom name="neck" type="cylinder" pos="0 0 0.13" size="0.012 0.02" mass="0.02"/>
    </body>
  </worldbody>
</mujoco>
