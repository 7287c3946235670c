<!-- T1 Trash Collection: a table with two pieces of trash near G1's end; a light bin with two side
     tabs that Vega1 carries in its grippers. Poses here are nominal; duet_envs/tasks/
     trash_collection.py draws the episode's poses at reset. Dimensions are half-sizes in metres. -->
<mujoco model="trash_collection">
  <include file="arena.xml"/>
  <default>
    <default class="prop">
      <geom condim="3" friction="0.8 0.005 0.0001"/>
    </default>
    <default class="table_leg">
      <geom type="box" size="0.025 0.025 0.36" material="wood"/>
    </default>
    <default class="bin_wall">
      <geom type="box" condim="3" friction="0.8 0.005 0.0001" material="bin"/>
    </default>
  </default>
  <worldbody>
    <!-- The legs stand 0.13 m in from the long edges, so that the bin can slide under the edge. -->
    <body name="table" pos="0 0 0">
      <geom name="table_top" class="prop" type="box" size="0.6 0.35 0.02" pos="0 0 0.74" material="wood"/>
      <geom class="table_leg" pos="0.5 0.22 0.36"/>
      <geom class="table_leg" pos="-0.5 0.22 0.36"/>
      <geom class="table_leg" pos="0.5 -0.22 0.36"/>
      <geom class="table_leg" pos="-0.5 -0.22 0.36"/>
    </body>
    <!-- Crumpled paper: light, 10 cm along the sweep line so the open gripper's two fingers
         (8 cm apart) always catch a piece. Its contacts are soft (solref time constant 0.06 s,
         MuJoCo's default is 0.02 s), as crumpled paper is: with the default, a piece falling
         into the bin in one 10 ms physics step rebounds off its floor hard enough to shake the
         bin out of Vega1's pinch on the thin tabs (6 of 10 seeds), which the milestones now
         count as a failure (the bin must stay held). -->
    <body name="trash_0" pos="-0.53 -0.14 0.79">
      <freejoint name="trash_0"/>
      <geom name="trash_0" class="prop" type="box" size="0.05 0.035 0.03" mass="0.03"
            rgba="0.85 0.85 0.75 1" friction="0.4 0.005 0.0001" solref="0.06 1"/>
    </body>
    <body name="trash_1" pos="-0.53 -0.25 0.79">
      <freejoint name="trash_1"/>
      <geom name="trash_1" class="prop" type="box" size="0.05 0.035 0.03" mass="0.03"
            rgba="0.7 0.75 0.85 1" friction="0.4 0.005 0.0001" solref="0.06 1"/>
    </body>
    <!-- The bin (a basket): inner 0.3 x 0.25 x 0.2 m, a thick floor against tunnelling, and a tab
         on each side wall at rim height for Vega1's grippers (fingers above and below). Frame:
         origin at the floor's underside centre, x across the tabs. -->
    <body name="bin" pos="-0.53 -0.455 0.4">
      <freejoint name="bin"/>
      <geom name="bin_floor" class="bin_wall" size="0.16 0.135 0.015" pos="0 0 0.015" mass="0.12"/>
      <!-- The tab-side walls are 1 cm thick (outer faces at +-0.15 m), so that Vega1's wrists,
           which collide, clear them by 5 mm while its pads hold the tabs (grasp sites at
           +-0.19 m); the tabs reach in to the walls. -->
      <geom name="bin_wall_px" class="bin_wall" size="0.005 0.135 0.1" pos="0.145 0 0.13" mass="0.06"/>
      <geom name="bin_wall_nx" class="bin_wall" size="0.005 0.135 0.1" pos="-0.145 0 0.13" mass="0.06"/>
      <geom name="bin_wall_py" class="bin_wall" size="0.14 0.01 0.1" pos="0 0.125 0.13" mass="0.06"/>
      <geom name="bin_wall_ny" class="bin_wall" size="0.14 0.01 0.1" pos="0 -0.125 0.13" mass="0.06"/>
      <geom name="bin_tab_px" class="bin_wall" size="0.04 0.03 0.006" pos="0.19 0 0.224" mass="0.01"/>
      <geom name="bin_tab_nx" class="bin_wall" size="0.04 0.03 0.006" pos="-0.19 0 0.224" mass="0.01"/>
    </body>
  </worldbody>
</mujoco>
