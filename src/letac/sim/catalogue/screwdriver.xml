<!-- The catalogue screwdriver's rigid-body shape (letac.sim.scene): held by its handle, shaft up.
     Metres; origin at the grasp point (the handle's middle); z up. The handle's radius is the
     catalogue's half-width (28 mm across), its length the surface's 90 mm; the shaft, 6 mm across
     and 100 mm long, carries the tip that meets the collision experiment's obstacle. Masses are
     rescaled by the world to the catalogue's mass_kg (estimates: handle 60 g, steel shaft 20 g). -->
<mujoco model="screwdriver">
  <worldbody>
    <body name="object">
      <geom name="handle" type="cylinder" size="0.014 0.045" mass="0.06"/>
      <geom name="shaft" type="cylinder" pos="0 0 0.095" size="0.003 0.05" mass="0.02"/>
    </body>
  </worldbody>
</mujoco>
