<!-- T3 Board Tilting: a whiteboard on a table against a wall, three items on it, a bin beside the
     table's -y edge.
     Poses here are nominal; duet_envs/tasks/board_tilting.py draws the episode's poses at reset.
     Dimensions are half-sizes in metres. -->
<mujoco model="board_tilting">
  <include file="arena.xml"/>
  <default>
    <default class="prop">
      <geom condim="3" friction="0.8 0.005 0.0001"/>
    </default>
    <default class="board_panel">
      <geom type="box" size="0.14 0.25 0.009" mass="0.3" material="whiteboard" friction="0.2 0.005 0.0001"/>
    </default>
    <!-- Spring stiffness in N m / rad per seam (panels 0.28 m long): torsion 1.4 (GJ = 0.39 N m^2),
         bending 0.9 (EI = 0.25 N m^2), their ratio that of an isotropic plate, (1 + nu) / 2. -->
    <default class="board_twist">
      <joint type="hinge" axis="1 0 0" stiffness="1.4" damping="0.1"/>
    </default>
    <default class="board_bend">
      <joint type="hinge" axis="0 1 0" stiffness="0.9" damping="0.1"/>
    </default>
    <default class="table_leg">
      <geom type="box" size="0.025 0.025 0.36" material="wood"/>
    </default>
  </default>
  <asset>
    <material name="wall" rgba="0.78 0.78 0.74 1" reflectance="0"/>
  </asset>
  <worldbody>
    <!-- The table stands against a wall as long as the board: its far edge is reached only from
         its ends. -->
    <geom name="wall" type="box" size="0.8 0.05 0.8" pos="0 0.45 0.8" material="wall"/>
    <body name="table" pos="0 0 0">
      <geom name="table_top" class="prop" type="box" size="0.6 0.35 0.02" pos="0 0 0.74" material="wood"/>
      <geom class="table_leg" pos="0.55 0.3 0.36"/>
      <geom class="table_leg" pos="-0.55 0.3 0.36"/>
      <geom class="table_leg" pos="0.55 -0.3 0.36"/>
      <geom class="table_leg" pos="-0.55 -0.3 0.36"/>
    </body>
    <!-- A light, flexible whiteboard (1.4 x 0.5 m, 1.5 kg), longer than the table so that its
         ends overhang it and a gripper can close on them. Its -y edge overhangs the table's -y
         edge by about 3 cm: tilted about it, the items slide off toward the bin. Five panels along
         its length, the middle one the free body "board", each joined to the next by a torsion
         spring (about the board's long axis) and a bending spring (about its width): the board
         twists when one end alone is lifted (the task file says why). -->
    <body name="board" pos="0 -0.13 0.769">
      <freejoint name="board"/>
      <geom name="board" class="board_panel"/>
      <body name="board_l1" pos="-0.28 0 0">
        <joint name="board_l1_twist" class="board_twist" pos="0.14 0 0"/>
        <joint name="board_l1_bend" class="board_bend" pos="0.14 0 0"/>
        <geom name="board_l1" class="board_panel"/>
        <body name="board_l2" pos="-0.28 0 0">
          <joint name="board_l2_twist" class="board_twist" pos="0.14 0 0"/>
          <joint name="board_l2_bend" class="board_bend" pos="0.14 0 0"/>
          <geom name="board_l2" class="board_panel"/>
        </body>
      </body>
      <body name="board_r1" pos="0.28 0 0">
        <joint name="board_r1_twist" class="board_twist" pos="-0.14 0 0"/>
        <joint name="board_r1_bend" class="board_bend" pos="-0.14 0 0"/>
        <geom name="board_r1" class="board_panel"/>
        <body name="board_r2" pos="0.28 0 0">
          <joint name="board_r2_twist" class="board_twist" pos="-0.14 0 0"/>
          <joint name="board_r2_bend" class="board_bend" pos="-0.14 0 0"/>
          <geom name="board_r2" class="board_panel"/>
        </body>
      </body>
    </body>
    <body name="item_eraser" pos="-0.2 -0.13 0.793">
      <freejoint name="item_eraser"/>
      <geom name="item_eraser" class="prop" type="box" size="0.06 0.025 0.015" mass="0.08"
            rgba="0.15 0.15 0.6 1" friction="0.2 0.005 0.0001"/>
    </body>
    <body name="item_notepad" pos="0 -0.13 0.788">
      <freejoint name="item_notepad"/>
      <geom name="item_notepad" class="prop" type="box" size="0.038 0.038 0.01" mass="0.06"
            rgba="0.95 0.85 0.2 1" friction="0.2 0.005 0.0001"/>
    </body>
    <body name="item_block" pos="0.2 -0.1 0.803">
      <freejoint name="item_block"/>
      <geom name="item_block" class="prop" type="box" size="0.025 0.025 0.025" mass="0.12"
            rgba="0.8 0.2 0.2 1" friction="0.2 0.005 0.0001"/>
    </body>
    <!-- The bin stands on the floor against the table's -y side; a mocap body so that a reset can
         move it without recompiling. Inner half-sizes 0.6 x 0.25, walls 0.4 m high. -->
    <body name="container" mocap="true" pos="0 -0.63 0">
      <!-- A thick floor: a thin item falling 0.7 m moves 1.6 cm per physics step and tunnels through
           a thin one. -->
      <geom name="container_floor" class="prop" type="box" size="0.62 0.27 0.03" pos="0 0 0.03" material="bin"/>
      <geom name="container_wall_px" class="prop" type="box" size="0.01 0.27 0.2" pos="0.61 0 0.2" material="bin"/>
      <geom name="container_wall_nx" class="prop" type="box" size="0.01 0.27 0.2" pos="-0.61 0 0.2" material="bin"/>
      <geom name="container_wall_py" class="prop" type="box" size="0.62 0.01 0.2" pos="0 0.26 0.2" material="bin"/>
      <geom name="container_wall_ny" class="prop" type="box" size="0.62 0.01 0.2" pos="0 -0.26 0.2" material="bin"/>
    </body>
  </worldbody>
</mujoco>
