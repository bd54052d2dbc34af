<!--
  Crab-like quadruped of Cerny & Kubalik (section 2, Fig. 2): 17 identical cube
  blocks, edge 0.1 m.  Five blocks form a rigid torso in a row along x (the torso
  joints of the real robot are fixed, so the torso is one body of 5 blocks).  Four
  identical legs of 3 blocks stick out of the end blocks of the torso, two towards
  north (+y) and two towards south (-y).  The robot walks sideways, like a crab,
  along its legs: north is the walking direction.

  Every leg block carries a movable arm on an axle through the block's centre;
  the arm is docked to the neighbouring block nearer the torso, so joint k of a
  leg turns leg block k, and the blocks beyond it, about an axle through the
  centre of block k.  Joint planes, in each leg's own frame (+y pointing away
  from the torso; the south legs are the north legs turned 180 deg about z):
    lift  (block 1, vertical plane, axle along x): positive angles swing the
          whole leg down, which pushes the torso up off the floor.
    knee  (block 2, vertical plane, axle along x): positive angles bend the
          outer block (the foot) down.
    twist (block 3, horizontal plane, axle along the foot's own z): turns the
          foot block about its vertical axis; with the foot on the floor this
          gives the body a yaw moment, so the robot can steer.
  All 12 joints span -pi/2..pi/2 (section 2).

  THE SERVO: ROBOTIS Dynamixel MX-64 at 12 V (e-Manual, MX-64T/R/AT/AR
  specifications): stall torque 6.0 N m (at 12 V, 4.1 A), no-load speed 63 rpm
  = 6.60 rad/s (at 12 V), gear ratio 200:1, 126 g.  It is powered at 12 V, the
  middle of a 3-cell Li-ion pack's range (11.1 V nominal, 12.6 V full).  The
  lighter AX-12A class (1.5 N m) cannot lift this robot: standing takes about
  3 N m at each lift joint (see the tests), so we chose the stronger class, not
  lighter blocks.  Which MJCF attribute carries which figure:
    position forcerange="-6 6"   stall torque.  The servo drives its motor with
                                 a PWM duty proportional to the position error,
                                 saturating at full duty, where a motor at rest
                                 gives its stall torque.
    position kp="29.3"           the servo's own position loop: MX-64 (2.0)
                                 default Position P Gain 850, KPP = 850 / 128
                                 duty counts per encoder pulse; 4096 pulses/rev
                                 = 651.9 pulses/rad, full duty = PWM limit 885,
                                 so duty 4.89 per rad of error and kp = 6.0 N m
                                 x 4.89 /rad = 29.3 N m/rad (full torque at an
                                 error of 0.20 rad, 11.7 deg).  Rhoban's BAM
                                 identification of the MX-64 (duty gain 0.159 per
                                 firmware unit at its P gain 32, i.e. 5.1 /rad)
                                 agrees within 5 %.  Default D gain 0: kv 0.
    joint damping="0.909"        the DC motor's torque-speed line: torque falls
                                 from the stall torque at rest to zero at the
                                 no-load speed, a slope of 6.0 N m / 6.60 rad/s
                                 = 0.909 N m s/rad (back-EMF at full duty).
                                 With forcerange it gives exactly that line.
    joint armature="0.012"       rotor inertia reflected through the 200:1
                                 gears, kg m^2, and
    joint frictionloss="0.09"    gear friction, N m: both measured on an MX-64
                                 by Rhoban's BAM identification (pendulum bench,
                                 coulomb-viscous model M1: armature 0.01195,
                                 friction_base 0.0904; its viscous term, 0.012
                                 N m s/rad, is inside the datasheet's no-load
                                 speed and not added again).
  Unloaded, a joint therefore tops out at (6.0 - 0.09) / 0.909 = 6.5 rad/s.

  THE BLOCKS: 0.5 kg each (8.5 kg in all), the bill of materials of a 10 cm
  module: one MX-64 126 g (datasheet), a 3S pack of 18650 Li-ion cells 146 g
  (Panasonic NCR18650B datasheet: 48.5 g max per cell), electronics and
  connectors about 60 g, an ABS shell of 2 mm walls 120 g (115 cm^3 at
  1.04 g/cm^3), arm and docking hardware about 50 g: 502 g.  Published modules
  of this size weigh as much (ATRON, 11 cm: 0.85 kg; M-TRAN III, 6.5 x 6.5 x
  13 cm: 0.42 kg).  Inertia: MuJoCo's solid box of that mass (m a^2 / 6 =
  8.3e-4 kg m^2 per block); battery and motor sit near the centre, so a real
  block is a little less inert, within the x1.2 of the reality-gap check.

  FRICTION: 0.5 sliding, ABS-like plastic shells on a hard floor (wood, tiles,
  linoleum), where tabulated plastic-on-hard-surface coefficients lie between
  0.3 and 0.6 (e.g. the Engineering ToolBox's friction table); the reality-gap
  check (gaitjax.reality_gap) replays every gait at x0.7 and x1.3 of it.
  Torsional and rolling friction are MuJoCo's defaults.

  The robot starts lying flat on the floor (all joints at zero).  Only robot -
  floor contacts exist (contype 1 / conaffinity 0 on the robot, the reverse on
  the floor): no self-contacts, which keeps MJX's contact count small.

  Control runs at 125 Hz (section 3.3.1, footnote 3): timestep 0.004 s, and the
  simulator takes 2 physics steps per control step (see gaitjax.robot).  Measured
  against 0.5 ms steps (benchmarks/timestep_convergence.py, README "The timestep"),
  the mean end point of the sanity gait and four evolved gaits drifts by 1.0-8.3 %
  of the distance walked at 4 ms x 2 (median 2.9 %), 0.2-2.2 % at 2 ms x 4, 0.2-0.9 %
  at 1 ms x 8 and 1.8-9.9 % at 8 ms x 1.  The motor relaxes in J / b = 13 ms, the
  stiffest time scale of the model.  Only 1 ms steps stay within 1 %, at about 3.5
  times the cost of 4 ms ones, which this project's 2-core budget cannot pay for the
  experiment; we keep 4 ms x 2 and check every best gait at 2 ms in the reality-gap
  check (gaitjax.reality_gap), so a gait that lives on integration error shows.

  Solver: Newton with at most 20 iterations and 20 line-search steps.  With the cap
  of 4 used before, the result depended on the timestep through the unconverged
  solver (4 ms steps drifted 6-7 % on every gait); native MuJoCo stops at the
  tolerance and costs about the same.  MJX runs every simulation of a batch to the
  cap, so it pays the full 20.
-->
<mujoco model="crab_quadruped">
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
    <position name="ne_lift" joint="ne_lift" class="servo"/>
    <position name="ne_knee" joint="ne_knee" class="servo"/>
    <position name="ne_twist" joint="ne_twist" class="servo"/>
    <position name="sw_lift" joint="sw_lift" class="servo"/>
    <position name="sw_knee" joint="sw_knee" class="servo"/>
    <position name="sw_twist" joint="sw_twist" class="servo"/>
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
