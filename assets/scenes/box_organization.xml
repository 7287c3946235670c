<!-- T2 Box Organization: a table with a taped workspace region and G1's object in it, a low stand
     beside the table with the box Vega1 brings over.
     Poses here are nominal; duet_envs/tasks/box_organization.py draws the episode's poses at reset.
     Dimensions are half-sizes in metres. -->
<mujoco model="box_organization">
  <include file="arena.xml"/>
  <asset>
    <material name="cardboard" rgba="0.72 0.55 0.35 1" reflectance="0"/>
    <material name="object_light" rgba="0.95 0.95 0.95 1" reflectance="0"/>
    <material name="object_dark" rgba="0.05 0.05 0.05 1" reflectance="0"/>
    <material name="tape" rgba="0.85 0.15 0.1 1" reflectance="0"/>
    <material name="stand" rgba="0.3 0.3 0.33 1" reflectance="0"/>
  </asset>
  <default>
    <default class="prop">
      <geom condim="3" friction="0.8 0.005 0.0001"/>
    </default>
    <default class="table_leg">
      <geom type="box" size="0.025 0.025 0.36" material="wood"/>
    </default>
    <!-- Tape on the table top: drawn 0.5 mm above it, no collisions, no mass. -->
    <default class="tape">
      <geom type="box" material="tape" contype="0" conaffinity="0" mass="0"/>
    </default>
  </default>
  <worldbody>
    <!-- G1 stands at the table's -x side, Vega1 works from its +x side. Table top x -0.31 .. 0.25,
         y -0.45 .. 0.45; the legs stand wide enough apart for Vega1's chassis (0.5 m wide) to
         roll a little under the top. -->
    <body name="table" pos="-0.03 0 0">
      <geom name="table_top" class="prop" type="box" size="0.28 0.45 0.02" pos="0 0 0.74" material="wood"/>
      <geom class="table_leg" pos="0.25 0.42 0.36"/>
      <geom class="table_leg" pos="-0.25 0.42 0.36"/>
      <geom class="table_leg" pos="0.25 -0.42 0.36"/>
      <geom class="table_leg" pos="-0.25 -0.42 0.36"/>
    </body>
    <!-- The workspace region x -0.10 .. 0.20, y -0.18 .. 0.18, outlined by tape laid just outside
         it. The -x strip is the boundary line Vega1 places the box against. -->
    <body name="workspace" pos="0 0 0">
      <geom name="boundary_line" class="tape" size="0.006 0.192 0.0005" pos="-0.106 0 0.7605"/>
      <geom name="region_edge_far" class="tape" size="0.006 0.192 0.0005" pos="0.206 0 0.7605"/>
      <geom name="region_edge_left" class="tape" size="0.15 0.006 0.0005" pos="0.05 0.186 0.7605"/>
      <geom name="region_edge_right" class="tape" size="0.15 0.006 0.0005" pos="0.05 -0.186 0.7605"/>
    </body>
    <!-- G1's object, a white box with a black band, inside the workspace region. -->
    <body name="object" pos="-0.03 0 0.8">
      <freejoint name="object"/>
      <geom name="object" class="prop" type="box" size="0.03 0.03 0.04" mass="0.25" material="object_light"/>
      <geom name="object_band" type="box" size="0.0305 0.0305 0.012" mass="0" material="object_dark"
            contype="0" conaffinity="0"/>
    </body>
    <!-- The low stand Vega1 picks the box from: a mocap body, so that a reset can move it without
         recompiling. Its top (0.60 m high) is 2 cm longer in x and 4 cm narrower in y than the box:
         no edge of the two faces coincides (a degenerate box-box contact makes boxes jump). -->
    <body name="stand" mocap="true" pos="0.1 -0.78 0">
      <geom name="stand_top" class="prop" type="box" size="0.09 0.10 0.02" pos="0 0 0.58" material="stand"/>
      <geom name="stand_post" class="prop" type="box" size="0.03 0.03 0.28" pos="0 0 0.28" material="stand"/>
      <geom name="stand_foot" class="prop" type="box" size="0.15 0.15 0.01" pos="0 0 0.01" material="stand"/>
    </body>
    <!-- The box Vega1 carries: 0.16 x 0.24 x 0.12 m, 0.7 kg, with two handle tabs on its +x face
         (the face toward Vega1) 8 cm above its bottom: Vega1's grippers close on them with one
         finger above and one below, as on a crate's handles. -->
    <body name="box" pos="0.1 -0.78 0.66">
      <freejoint name="box"/>
      <geom name="box" class="prop" type="box" size="0.08 0.12 0.06" mass="0.6" material="cardboard"/>
      <geom name="box_tab_left" class="prop" type="box" size="0.0225 0.02 0.01" pos="0.1025 0.07 0.02"
            mass="0.05" material="cardboard"/>
      <geom name="box_tab_right" class="prop" type="box" size="0.0225 0.02 0.01" pos="0.1025 -0.07 0.02"
            mass="0.05" material="cardboard"/>
    </body>
  </worldbody>
</mujoco>
