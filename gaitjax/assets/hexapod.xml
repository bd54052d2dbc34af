<!--
  A hexapod of the same modules as the crab (crab_quadruped.xml): 23 identical cube
  blocks, edge 0.1 m.  The torso is the crab's, five blocks welded in a row along x;
  six legs of 3 blocks stick out of its end blocks and its central block, three
  towards north (+y) and three towards south (-y).  It walks as the crab does,
  sideways along its legs: north is the walking direction.

  Every leg is a crab leg (lift, knee, twist, from the torso outwards; see the crab's
  header for what each joint does), and every physical constant is the crab's, the
  same module: the joints are Dynamixel MX-64 servos at 12 V and the blocks weigh
  0.5 kg.  Their sources are in crab_quadruped.xml's header, figure by figure:
    position forcerange="-6 6"   MX-64 e-Manual: stall torque 6.0 N m at 12 V.
    position kp="29.3"           MX-64 (2.0) default Position P Gain 850 at the
                                 PWM limit 885 (e-Manual); Rhoban's BAM agrees.
    joint damping="0.909"        stall torque / no-load speed, 6.0 / 6.60 N m s/rad
                                 (e-Manual: 63 rpm at 12 V).
    joint armature="0.012"       rotor inertia through the 200:1 gears, and
    joint frictionloss="0.09"    gear friction: Rhoban's BAM identification of the
                                 MX-64 (armature 0.01195, friction_base 0.0904).
    geom mass="0.5"              a block's bill of materials (the crab's header).
    friction="0.5 ..."           ABS-like plastic on a hard floor (Engineering
                                 ToolBox's table: 0.3-0.6).

  What differs from the crab: two more legs (6 blocks, 3 kg more: 11.5 kg), the
  middle pair on the central torso block, whose site the fitness tracks.  Leg
  centres stay 0.2 m apart along x, more than a foot block's reach when it twists
  (its corner is 0.071 m from its axle), so neighbouring legs never pass through
  each other, although the model has no self-contacts (as the crab's).  Standing
  asks less of each lift joint than on the crab: 11.5 kg over 6 legs against 8.5 kg
  over 4.

  The robot starts lying flat on the floor (all joints at zero).  Control at 125 Hz,
  timestep 0.004 s and 2 physics steps per control step, as the crab (its header
  gives the timestep's convergence study).
-->
<mujoco model="hexapod">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.004" integrator="implicitfast" iterations="20" ls_iterations="20">
    <flag eulerdamp="disable"/>
  </option>

  <asset>
    <!-- visuals only: a grid of 1 block edge on the floor, to see the robot move -->
    <texture name="grid" type="2d" builtin="checker" width="64" height="64"
             rgb1="0.42 0.47 0.52" rgb2="0.36 0.40 0.45"/>
    <material name="floor" texture="grid" texrepeat="5 5" texuniform="true"/>
  </asset>

  <default>
    <default class="block">
      <!-- mass: the bill of materials in the header; friction: ABS on a hard floor -->
      <geom type="box" size="0.05 0.05 0.05" mass="0.5" contype="1" conaffinity="0"
            friction="0.5 0.005 0.0001" rgba="0.85 0.55 0.15 1"/>
    </default>
    <default class="servo">
      <!-- Dynamixel MX-64 at 12 V; each figure's source is in the header -->
      <joint type="hinge" range="-1.5707963 1.5707963" damping="0.909" armature="0.012"
             frictionloss="0.09"/>
      <position kp="29.3" kv="0" ctrlrange="-1.5707963 1.5707963" forcerange="-6 6"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1"
          friction="0.5 0.005 0.0001" material="floor"/>

    <body name="torso" pos="0 0 0.05">
      <freejoint name="root"/>
      <!-- five torso blocks welded into one box of 0.5 x 0.1 x 0.1 m -->
      <geom name="torso" class="block" size="0.25 0.05 0.05" mass="2.5" rgba="0.2 0.4 0.8 1"/>
      <!-- the central torso block: the fitness tracks this site -->
      <site name="center" pos="0 0 0" size="0.01"/>

      <body name="nw_block1" pos="-0.2 0.1 0">
        <joint name="nw_lift" class="servo" axis="-1 0 0"/>
        <geom name="nw_block1" class="block"/>
        <body name="nw_block2" pos="0 0.1 0">
          <joint name="nw_knee" class="servo" axis="-1 0 0"/>
          <geom name="nw_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="nw_block3" pos="0 0.1 0">
            <joint name="nw_twist" class="servo" axis="0 0 1"/>
            <geom name="nw_block3" class="block"/>
          </body>
        </body>
      </body>

      <body name="nc_block1" pos="0 0.1 0">
        <joint name="nc_lift" class="servo" axis="-1 0 0"/>
        <geom name="nc_block1" class="block"/>
        <body name="nc_block2" pos="0 0.1 0">
          <joint name="nc_knee" class="servo" axis="-1 0 0"/>
          <geom name="nc_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="nc_block3" pos="0 0.1 0">
            <joint name="nc_twist" class="servo" axis="0 0 1"/>
            <geom name="nc_block3" class="block"/>
          </body>
        </body>
      </body>

      <body name="ne_block1" pos="0.2 0.1 0">
        <joint name="ne_lift" class="servo" axis="-1 0 0"/>
        <geom name="ne_block1" class="block"/>
        <body name="ne_block2" pos="0 0.1 0">
          <joint name="ne_knee" class="servo" axis="-1 0 0"/>
          <geom name="ne_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="ne_block3" pos="0 0.1 0">
            <joint name="ne_twist" class="servo" axis="0 0 1"/>
            <geom name="ne_block3" class="block"/>
          </body>
        </body>
      </body>

      <body name="sw_block1" pos="-0.2 -0.1 0" euler="0 0 3.14159265">
        <joint name="sw_lift" class="servo" axis="-1 0 0"/>
        <geom name="sw_block1" class="block"/>
        <body name="sw_block2" pos="0 0.1 0">
          <joint name="sw_knee" class="servo" axis="-1 0 0"/>
          <geom name="sw_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="sw_block3" pos="0 0.1 0">
            <joint name="sw_twist" class="servo" axis="0 0 1"/>
            <geom name="sw_block3" class="block"/>
          </body>
        </body>
      </body>

      <body name="sc_block1" pos="0 -0.1 0" euler="0 0 3.14159265">
        <joint name="sc_lift" class="servo" axis="-1 0 0"/>
        <geom name="sc_block1" class="block"/>
        <body name="sc_block2" pos="0 0.1 0">
          <joint name="sc_knee" class="servo" axis="-1 0 0"/>
          <geom name="sc_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="sc_block3" pos="0 0.1 0">
            <joint name="sc_twist" class="servo" axis="0 0 1"/>
            <geom name="sc_block3" class="block"/>
          </body>
        </body>
      </body>

      <body name="se_block1" pos="0.2 -0.1 0" euler="0 0 3.14159265">
        <joint name="se_lift" class="servo" axis="-1 0 0"/>
        <geom name="se_block1" class="block"/>
        <body name="se_block2" pos="0 0.1 0">
          <joint name="se_knee" class="servo" axis="-1 0 0"/>
          <geom name="se_block2" class="block" rgba="0.7 0.4 0.1 1"/>
          <body name="se_block3" pos="0 0.1 0">
            <joint name="se_twist" class="servo" axis="0 0 1"/>
            <geom name="se_block3" class="block"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="nw_lift" joint="nw_lift" class="servo"/>
    <position name="nw_knee" joint="nw_knee" class="servo"/>
    <position name="nw_twist" joint="nw_twist" class="servo"/>
    <position name="nc_lift" joint="nc_lift" class="servo"/>
    <position name="nc_knee" joint="nc_knee" class="servo"/>
    <position name="nc_twist" joint="nc_twist" class="servo"/>
    <position name="ne_lift" joint="ne_lift" class="servo"/>
    <position name="ne_knee" joint="ne_knee" class="servo"/>
    <position name="ne_twist" joint="ne_twist" class="servo"/>
    <position name="sw_lift" joint="sw_lift" class="servo"/>
    <position name="sw_knee" joint="sw_knee" class="servo"/>
    <position name="sw_twist" joint="sw_twist" class="servo"/>
    <position name="sc_lift" joint="sc_lift" class="servo"/>
    <position name="sc_knee" joint="sc_knee" class="servo"/>
    <position name="sc_twist" joint="sc_twist" class="servo"/>
    <position name="se_lift" joint="se_lift" class="servo"/>
    <position name="se_knee" joint="se_knee" class="servo"/>
    <position name="se_twist" joint="se_twist" class="servo"/>
  </actuator>

  <sensor>
    <!-- what the simulators record at every physics step: the tracked position, its
         velocity (exploding velocities mark a diverged simulation) and the clock
         (MuJoCo resets a simulation whose accelerations blow up, which restarts it) -->
    <framepos name="center_pos" objtype="site" objname="center"/>
    <framelinvel name="center_vel" objtype="site" objname="center"/>
    <clock name="clock"/>
  </sensor>
</mujoco>
