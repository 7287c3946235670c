<!-- The shared arena every task scene includes: options, floor, lights, the overview camera.
     Render settings favour software rendering (llvmpipe): no shadows, no offscreen MSAA, no
     reflections; they cost 5-20x there. -->
<mujoco model="duet_arena">
  <compiler angle="radian" autolimits="true"/>
  <!-- 100 Hz physics (10 ms), 10 substeps per 10 Hz env step. 5 ms cost 1.6-2x the physics time
       and changed no expert's success (50/50 on every task and variant at both); at 10 ms the
       impratio must come down from 10 to 3, or TrashCollection's bin slips out of Vega1's fingers
       (0/4 at 10 ms with impratio 10). implicitfast integrates the actuators' damping implicitly;
       elliptic cones with impratio keep finger grasps from slipping. The solver keeps MuJoCo's
       default iteration limits: capped at 30/10, resting boxes on the board jumped with elliptic
       cones. See duet_envs/env.py for the timing table. -->
  <option timestep="0.01" integrator="implicitfast" cone="elliptic" impratio="3">
    <flag warmstart="enable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="480"/>
    <!-- Coarser tessellation of capsules, spheres and boxes: software rasterising is vertex-bound
         here; 12 x 8 slices instead of 28 x 16 and one quad per box face halve the cost of an
         egocentric image (benchmarks/speed.py) and look the same at 224 x 224. -->
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="8" numquads="1"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <rgba haze="0.15 0.2 0.25 1"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.42 0.44 0.47" rgb2="0.36 0.38 0.41"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0"/>
    <material name="wood" rgba="0.55 0.4 0.28 1" reflectance="0"/>
    <material name="whiteboard" rgba="0.96 0.96 0.96 1" reflectance="0"/>
    <material name="bin" rgba="0.2 0.35 0.6 1" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"
           diffuse="0.6 0.6 0.6"/>
    <!-- The plane's third size is its rendering grid: MuJoCo tessellates a plane into squares of
         that side when it builds the render context. At 0.05 m this 12 m floor was 57,600 quads,
         half of every egocentric image's cost in software rendering; 2 m draws the same pixels
         (bit for bit) in half the time. Collisions do not use it. -->
    <geom name="floor" type="plane" size="6 6 2" material="floor" friction="1 0.005 0.0001"/>
    <!-- The third-person view (render_mode="rgb_array"). Each task moves it to frame both robots in
         its own scene (its `overview_camera`, applied by duet_envs/scene.py); this pose is the
         default for a task without one. -->
    <camera name="overview" pos="1.3 -2.3 2.3" xyaxes="0.838 0.545 -0.000 -0.322 0.496 0.806" fovy="50"/>
  </worldbody>
</mujoco>
