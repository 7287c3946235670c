<!-- T4 Doll Passing: a plush doll sits on a stool beside the robots; Vega1 picks it up and hands it
     to G1. Poses here are nominal; duet_envs/tasks/doll_passing.py draws the episode's poses at
     reset. Dimensions are half-sizes in metres; the doll's frame is x forward (its belly), y to its
     left, z up (head). -->
<mujoco model="doll_passing">
  <include file="arena.xml"/>
  <default>
    <default class="prop">
      <geom condim="3" friction="0.8 0.005 0.0001"/>
    </default>
    <!-- Plush: cloth on cloth and cloth on wood grip about as well as 0.8. The limbs' hinges are
         damped at least critically (light limbs flop and settle, never ring). Plush is soft: its
         contacts have twice MuJoCo's default time constant (solref 0.04), which also keeps the
         light doll finite when a fast arm strikes it (random actions: 2/30 episodes unstable at
         the default, 0/30 and 1/30 over two seed sets with 0.04). -->
    <default class="doll">
      <geom condim="3" friction="0.8 0.005 0.0001" material="plush" solref="0.04 1"/>
      <joint type="hinge" damping="0.003" armature="1e-5"/>
    </default>
  </default>
  <asset>
    <material name="plush" rgba="0.85 0.45 0.55 1" reflectance="0"/>
    <material name="felt" rgba="0.98 0.84 0.72 1" reflectance="0"/>
  </asset>
  <worldbody>
    <!-- A stool; a mocap body so that a reset can move it without recompiling. Its foot is a thin
         visual disk, lower than Vega1's chassis. -->
    <body name="stand" mocap="true" pos="0 -0.5 0">
      <geom name="stand_top" class="prop" type="box" size="0.12 0.12 0.02" pos="0 0 0.70" material="wood"/>
      <geom name="stand_post" class="prop" type="box" size="0.02 0.02 0.34" pos="0 0 0.34" material="wood"/>
      <geom name="stand_foot" type="cylinder" size="0.1 0.008" pos="0 0 0.008" material="wood"
            contype="0" conaffinity="0"/>
    </body>
    <!-- The doll sits on the stool facing -y, legs forward on the seat, arms held out for a hug.
         Torso: 5 cm thick (the grasped dimension), 6 cm wide, 15 cm tall. About 0.3 kg in all. -->
    <body name="doll" pos="0 -0.46 0.795" quat="0.7071068 0 0 -0.7071068">
      <!-- Damped tumbling (0.005 N m s per rad, and N s per m, which is nothing beside its
           weight): plush drags in air and its stuffing rubs. At handover speeds (a few rad/s) the
           torque is about 0.01 N m; a fast arm's strike (over 100 rad/s) dies out within tenths
           of a second instead of diverging, which an undamped light jointed body spinning over a
           radian per 10 ms step does (random actions: 6 of 100 episodes unstable undamped, 0 of
           100 damped). -->
      <joint name="doll" type="free" damping="0.005"/>
      <geom name="doll_torso" class="doll" type="box" size="0.025 0.03 0.075" mass="0.16"/>
      <geom name="doll_head" class="doll" type="sphere" size="0.04" pos="0 0 0.11" mass="0.05"
            material="felt"/>
      <geom name="doll_eye_left" type="sphere" size="0.006" pos="0.036 0.014 0.12" rgba="0.05 0.05 0.05 1"
            contype="0" conaffinity="0" mass="0"/>
      <geom name="doll_eye_right" type="sphere" size="0.006" pos="0.036 -0.014 0.12" rgba="0.05 0.05 0.05 1"
            contype="0" conaffinity="0" mass="0"/>
      <!-- Arms rest on their lower limit, held out forward; pushed, they swing up. They sit above
           the grasp heights of both hands. -->
      <body name="doll_arm_left" pos="0.025 0.016 0.063">
        <joint name="doll_arm_left" class="doll" axis="0 -1 0" range="0 1.2"/>
        <geom name="doll_arm_left" class="doll" type="capsule" fromto="0 0 0 0.05 0 0" size="0.009" mass="0.015"/>
      </body>
      <body name="doll_arm_right" pos="0.025 -0.016 0.063">
        <joint name="doll_arm_right" class="doll" axis="0 -1 0" range="0 1.2"/>
        <geom name="doll_arm_right" class="doll" type="capsule" fromto="0 0 0 0.05 0 0" size="0.009" mass="0.015"/>
      </body>
      <!-- Legs lie forward on the seat, their undersides level with the torso's; lifted, they swing
           down to hang (positive angles lower them). -->
      <body name="doll_leg_left" pos="0.01 0.014 -0.063">
        <joint name="doll_leg_left" class="doll" axis="0 1 0" range="-0.3 1.75"/>
        <geom name="doll_leg_left" class="doll" type="capsule" fromto="0 0 0 0.085 0 0" size="0.012" mass="0.03"
              material="felt"/>
      </body>
      <body name="doll_leg_right" pos="0.01 -0.014 -0.063">
        <joint name="doll_leg_right" class="doll" axis="0 1 0" range="-0.3 1.75"/>
        <geom name="doll_leg_right" class="doll" type="capsule" fromto="0 0 0 0.085 0 0" size="0.012" mass="0.03"
              material="felt"/>
      </body>
    </body>
  </worldbody>
</mujoco>
